"""The energy audit of a whole mission closes (fuel + battery = shaft + losses, to 1e-9), with
and without failures; the battery's drop booked step by step is the drop of its stored energy
(the OCV integral and the capacitors), independently recomputed; every loss is positive; the fuel booked is the fuel burned; a run is
deterministic and nearly independent of the step size; the state message is complete and valid."""

from __future__ import annotations

import msgspec
import pytest

from cosim.contracts.messages import PowertrainState, decode, encode
from powertrain.model import Powertrain

# (seconds, powerd_W, tas_m_s, on_ground): a 25 min mission
MISSION = [
    (60, 8e3, 0.0, True),  # taxi
    (40, 200e3, 30.0, True),  # take-off roll
    (60, 200e3, 45.0, False),  # initial climb
    (300, 150e3, 50.0, False),  # climb
    (600, 85e3, 70.0, False),  # cruise
    (240, -20e3, 65.0, False),  # descent, regenerating
    (120, 30e3, 45.0, False),  # approach
    (60, -5e3, 20.0, True),  # landing roll and taxi
    (20, 5e3, 0.0, True),
]


def fly(
    pt: Powertrain, dt_s: float = 1 / 120, failures_at: dict[int, str] | None = None
) -> set[str]:
    cases = set()
    for k, (seconds, pd, tas, gnd) in enumerate(MISSION):
        if failures_at and k in failures_at:
            pt.inject(failures_at[k])
        for _ in range(round(seconds / dt_s)):
            pt.step(dt_s, pd, tas, gnd)
            cases.add(pt.flow_case)
    return cases


def test_mission_audit_closes():
    pt = Powertrain()
    fuel0 = pt.fuel_kg
    soc0 = pt.soc_norm
    cases = fly(pt)
    a = pt.audit()
    assert abs(a.residual_rel) < 1e-9
    assert a.fuel_J == pytest.approx((fuel0 - pt.fuel_kg) * pt.p.ice.fuel_lhv_J_kg, rel=1e-9)
    for name in ("ice_loss_J", "generator_loss_J", "motor_loss_J", "battery_loss_J"):
        assert getattr(a, name) > 0.0, name
    assert a.shaft_regen_J > 0.0
    assert a.shaft_net_J == pytest.approx(a.shaft_out_J - a.shaft_regen_J)
    # the bus closes too: generator + battery = motor DC input = shaft + motor losses
    assert a.generator_out_J + a.battery_out_J == pytest.approx(
        a.shaft_net_J + a.motor_loss_J, rel=1e-9
    )
    # the mission depletes the battery noticeably and burns a plausible amount of fuel
    assert soc0 - pt.soc_norm > 0.05  # ~7 kWh of the 82.9 kWh pack
    assert 5.0 < fuel0 - pt.fuel_kg < 20.0
    assert {"a", "c", "d"} <= cases


def test_booked_battery_drop_is_the_stored_energy_drop():
    pt = Powertrain()
    e0 = pt.battery.stored_J()
    fly(pt)
    a = pt.audit()
    # a mission crosses hundreds of points of the OCV table; the steps' drops add up to the drop
    # of the OCV integral to the rounding of the store (~95 MJ) and of ~1e5 summed steps
    drop = e0 - pt.battery.stored_J()
    assert a.battery_stored_drop_J == pytest.approx(drop, rel=1e-10)
    assert abs(a.residual_J) < 1e-12 * (a.fuel_J + abs(a.battery_stored_drop_J)) * pt.steps


def test_audit_closes_with_failures():
    pt = Powertrain()
    fly(pt, failures_at={3: "battery_string", 4: "ice", 5: "motor_derate"})
    a = pt.audit()
    assert a.isolated_J > 0.0
    assert abs(a.residual_rel) < 1e-9
    pt.repair("battery_string")
    a2 = pt.audit()
    assert abs(a2.residual_rel) < 1e-9


def test_deterministic():
    a, b = Powertrain(), Powertrain()
    fly(a)
    fly(b)
    assert a.state(1.0) == b.state(1.0)
    assert a.audit() == b.audit()


def test_step_size_changes_little():
    a, b = Powertrain(), Powertrain()
    fly(a, 1 / 120)
    fly(b, 1 / 30)
    assert b.soc_norm == pytest.approx(a.soc_norm, abs=2e-3)
    assert b.fuel_kg == pytest.approx(a.fuel_kg, rel=2e-3)


def test_state_message_complete_and_valid():
    pt = Powertrain()
    for _ in range(600):
        pt.step(1 / 120, 150e3, 40.0, False)
    s = pt.state(5.0, seq=7)
    assert isinstance(s, PowertrainState)
    assert s.seq == 7 and s.t_s == 5.0
    assert decode(PowertrainState, encode(s)) == s
    d = msgspec.structs.asdict(s)
    assert d["powerd_W"] == 150e3
    assert d["bat_stat"] == "normal"
    assert d["ice_available_W"] == pytest.approx(pt.p.ice.electrical_rated_W)
    assert d["battery_power_W"] == pytest.approx(d["motor_power_W"] - d["generator_power_W"])
    assert d["fuel_used_kg"] == pytest.approx(pt.p.ice.fuel_capacity_kg - d["fuel_kg"])
    assert d["battery_energy_J"] == pytest.approx(pt.battery.stored_J())
    # losses: everything that went in and did not reach the shaft
    fuel_W = pt.ice.fuel_power_W
    chem_W = pt.battery.chem_power_W
    assert d["losses_W"] == pytest.approx(fuel_W + chem_W - d["power_shaft_W"], rel=1e-9)
    assert d["regen_available_W"] == pt.regen_available_W


def test_bat_stat_thresholds():
    p = Powertrain().p.battery
    for soc, stat in (
        (0.9, "normal"),
        (p.soc_low_norm, "low"),
        (0.2, "low"),
        (p.soc_empty_norm, "empty"),
        (0.0, "empty"),
    ):
        assert Powertrain(soc0_norm=soc).state(0.0).bat_stat == stat
