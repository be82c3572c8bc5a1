"""Energy management: the rule-based strategy's rules (base load, peaks, charging below the
target SoC, battery only at high SoC, regeneration below the threshold), and another strategy
replacing it through the EnergyStrategy interface."""

from __future__ import annotations

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from powertrain.model import Powertrain
from powertrain.params import RuleBasedParams
from powertrain.strategy import EnergyStrategy, RuleBasedStrategy

DT = 1 / 120


def settle(pt, seconds, pd, tas=55.0, gnd=False):
    for _ in range(round(seconds / DT)):
        pt.step(DT, pd, tas, gnd)


def test_rule_based_is_an_energy_strategy():
    assert isinstance(RuleBasedStrategy(), EnergyStrategy)


def test_ice_carries_base_load_battery_the_peak():
    pt = Powertrain(soc0_norm=0.75)
    settle(pt, 20.0, 200e3)
    assert pt.generator_power_W == pytest.approx(pt.p.ice.electrical_rated_W, rel=0.01)
    assert pt.battery_power_W == pytest.approx(pt.motor_power_W - pt.generator_power_W)
    # the peak is the battery's up to its rating (here the pack's 110 kW power limit binds)
    assert pt.battery_power_W == pytest.approx(pt.battery.dis_max_W, rel=1e-6)
    assert pt.battery_power_W > 30e3


def test_charges_below_target_soc():
    sp = RuleBasedParams()
    pt = Powertrain(soc0_norm=sp.target_soc_norm - 0.1)
    settle(pt, 20.0, 40e3)
    # charge_power_W, or less where the cells' 0.7 C charge rating binds
    want = min(sp.charge_power_W, pt.battery.chg_max_W)
    assert pt.battery_power_W == pytest.approx(-want, rel=0.01)
    pt2 = Powertrain(soc0_norm=sp.target_soc_norm + 0.05)
    settle(pt2, 20.0, 40e3)
    assert abs(pt2.battery_power_W) < 100.0


def test_charging_limited_by_the_ice_rating():
    pt = Powertrain(soc0_norm=0.4)
    settle(pt, 20.0, 85e3)
    # 85 kW shaft is ~88.2 kW DC; the generator gives the rest of its 99.75 kW to the battery
    assert pt.generator_power_W == pytest.approx(pt.p.ice.electrical_rated_W, rel=0.01)
    assert -pt.battery_power_W == pytest.approx(pt.generator_power_W - pt.motor_power_W)


def test_battery_only_at_high_soc_and_ice_restart_hysteresis():
    sp = RuleBasedParams()
    pt = Powertrain(soc0_norm=0.95)
    settle(pt, 10.0, 20e3)  # DC load below battery_only_max_W
    assert pt.ice_mode == "off" and pt.flow_case == "d"
    settle(pt, 10.0, 26e3)  # between the two thresholds (DC 28.5 kW): stays off
    assert pt.ice_mode == "off"
    settle(pt, 10.0, sp.ice_start_load_W * 1.1)
    assert pt.ice_mode == "running"
    settle(pt, 10.0, 20e3)  # running at high SoC: stopped again
    assert pt.ice_mode == "off"


def test_stopped_ice_restarts_at_low_soc():
    sp = RuleBasedParams()
    pt = Powertrain(soc0_norm=sp.ice_on_soc_norm + 0.001)
    pt.strategy.reset()
    settle(pt, 1.0, 10e3)
    assert pt.ice_mode == "off"
    settle(pt, 60.0, 20e3)  # the battery alone carries it until the SoC falls below ice_on
    assert pt.soc_norm < sp.ice_on_soc_norm
    assert pt.ice_mode in ("starting", "running")


def test_regeneration_threshold():
    sp = RuleBasedParams(regen_threshold_W=-10e3)
    from dataclasses import replace

    from powertrain.params import PowertrainParams

    pt = Powertrain(replace(PowertrainParams(), strategy=sp), soc0_norm=0.8)
    settle(pt, 2.0, -5e3, 60.0)
    assert pt.power_shaft_W == 0.0  # above the threshold: dead band, no regeneration
    settle(pt, 2.0, -15e3, 60.0)
    assert pt.power_shaft_W == pytest.approx(-15e3)


class BatteryFirst:
    """Another strategy: the battery drives alone until it is low, then the ICE takes over."""

    def __init__(self) -> None:
        self.calls = 0

    def reset(self) -> None:
        pass

    def decide(
        self, powerd_W, load_W, soc_norm, ice_running, ice_available_W, charge_max_W, regen_max_W
    ):
        self.calls += 1
        shaft = max(powerd_W, -regen_max_W) if powerd_W < 0 else powerd_W
        if soc_norm > 0.4 or ice_available_W <= 0.0:
            return False, 0.0, shaft
        return True, min(max(load_W, 0.0), ice_available_W), shaft


def test_another_strategy_replaces_the_rules():
    s = BatteryFirst()
    assert isinstance(s, EnergyStrategy)
    pt = Powertrain(strategy=s, soc0_norm=0.75)
    settle(pt, 20.0, 60e3)
    assert s.calls == round(20.0 / DT)
    assert pt.flow_case == "d"  # the default rules would give (a) here
    assert pt.generator_power_W == 0.0
    assert abs(pt.audit().residual_rel) < 1e-6


def test_a_strategy_cannot_break_the_limits():
    class Greedy:
        def reset(self) -> None:
            pass

        def decide(self, *args):
            return True, 1e9, 1e9  # asks for everything

    pt = Powertrain(strategy=Greedy(), soc0_norm=0.9)
    settle(pt, 10.0, 50e3)
    assert pt.power_shaft_W <= 50e3 + 1e-6
    assert pt.generator_power_W <= pt.p.ice.electrical_rated_W + 1e-6
    assert -pt.battery_power_W <= pt.battery.chg_max_W + 1e-6


def test_full_battery_curtails_the_generator():
    """A strategy that wants the ICE at full power with no load and a full battery: the battery
    takes nothing, so the generator is curtailed to zero; the engine idles and the books close."""

    class AlwaysFull:
        def reset(self) -> None:
            pass

        def decide(self, *args):
            return True, 1e9, 0.0

    pt = Powertrain(strategy=AlwaysFull(), soc0_norm=1.0)
    fuel0 = pt.fuel_kg
    settle(pt, 10.0, 0.0)
    assert pt.ice_mode == "running"
    assert pt.battery.chg_max_W == 0.0
    assert pt.generator_power_W == 0.0 and pt.battery_power_W == 0.0
    idle_kg = pt.p.ice.idle_fuel_kg_h / 3600.0 * 10.0
    assert fuel0 - pt.fuel_kg == pytest.approx(idle_kg, rel=1e-6)
    assert abs(pt.audit().residual_rel) < 1e-6
    # with room in the battery the same strategy charges at the battery's limit
    pt2 = Powertrain(strategy=AlwaysFull(), soc0_norm=0.5)
    settle(pt2, 10.0, 0.0)
    assert -pt2.battery_power_W == pytest.approx(
        min(pt2.battery.chg_max_W, pt2.generator_power_W), rel=1e-6
    )
    assert pt2.generator_power_W <= pt2.battery.chg_max_W + 1e-6


_any_float = st.floats(min_value=-1e6, max_value=1e6) | st.just(float("nan"))


@settings(max_examples=60, deadline=None)
@given(
    outputs=st.lists(st.tuples(st.booleans(), _any_float, _any_float), min_size=1, max_size=30),
    powerd=st.floats(min_value=-60e3, max_value=250e3),
    soc0=st.floats(min_value=0.0, max_value=1.0),
)
# issue 14: a discharge from a point of the OCV table (SoC 0.5) was booked on the wrong segment
@example(
    outputs=[
        (False, float("nan"), 0.0),
        (False, float("nan"), 0.0),
        (False, float("nan"), 19646.0),
    ],
    powerd=19646.0,
    soc0=0.5,
)
# found with --hypothesis-seed=25: subnormal flows, whose rounding is not relative (the 1e-12 J floor)
@example(outputs=[(False, float("nan"), -2.225073858507e-311)], powerd=0.0, soc0=0.0)
def test_any_strategy_output_stays_within_the_physics(outputs, powerd, soc0):
    """Whatever a (faulty) strategy returns, NaN included, the model keeps every limit and the
    energy audit closes to the rounding of its steps."""

    class Scripted:
        def __init__(self) -> None:
            self.k = 0

        def reset(self) -> None:
            pass

        def decide(self, *args):
            out = outputs[self.k % len(outputs)]
            self.k += 1
            return out

    pt = Powertrain(strategy=Scripted(), soc0_norm=soc0)
    for _ in range(3 * len(outputs)):
        pt.step(0.05, powerd, 60.0, False)
        s = pt.state(0.0)
        assert s.power_shaft_W <= max(powerd, 0.0) + 1e-6
        assert s.power_shaft_W <= s.powera_W + 1e-6
        assert -s.power_shaft_W <= pt.regen_available_W + 1e-6
        assert 0.0 <= s.generator_power_W <= s.ice_available_W + 1e-6
        assert -pt.battery.chg_max_W - 1e-6 <= s.battery_power_W <= pt.battery.dis_max_W + 1e-6
        assert abs(s.generator_power_W + s.battery_power_W - s.motor_power_W) < 1e-6
        assert 0.0 <= s.soc_norm <= 1.0
    a = pt.audit()
    # every flow is booked step by step (the stored energy too), so the residual is the rounding
    # of the steps: a few ulps of each step's flows, summed over the steps (float64 eps 2.2e-16),
    # and 1e-12 J for subnormal flows (below 2.2e-308 rounding is absolute, not relative)
    moved = (
        a.fuel_J
        + abs(a.battery_stored_drop_J)
        + a.shaft_out_J
        + a.shaft_regen_J
        + a.ice_loss_J
        + a.generator_loss_J
        + a.motor_loss_J
        + a.battery_loss_J
    )
    assert abs(a.residual_J) <= 8 * 2.2e-16 * pt.steps * moved + 1e-12
