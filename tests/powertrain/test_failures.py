"""Each injected failure changes powera and the power-flow case as it physically would, and a
repair restores them: ICE, generator, loss of a battery string, motor derating, an empty tank."""

from __future__ import annotations

import pytest

from cosim.contracts.errors import UserError
from powertrain.model import FAILURES, Powertrain
from powertrain.motor import shaft_from_dc_W

DT = 1.0 / 120.0


def settle(
    pt: Powertrain, seconds: float, powerd_W: float, tas_m_s: float = 55.0, on_ground: bool = False
) -> None:
    for _ in range(round(seconds / DT)):
        pt.step(DT, powerd_W, tas_m_s, on_ground)


def battery_only_powera(pt: Powertrain) -> float:
    m = pt.p.motor
    return min(pt.motor_limit_W, shaft_from_dc_W(pt.battery.dis_max_W, m))


@pytest.mark.parametrize("failure", ["ice", "generator"])
def test_ice_or_generator_failure_leaves_the_battery_alone(failure):
    pt = Powertrain(soc0_norm=0.75)
    settle(pt, 20.0, 30e3)
    before = pt.state(0.0)
    assert before.flow_case == "a"
    pt.inject(failure)
    settle(pt, 1.0, 30e3)
    after = pt.state(1.0)
    assert after.ice_available_W == 0.0
    assert after.generator_power_W == 0.0
    assert after.flow_case == "d"
    assert after.powera_W == pytest.approx(battery_only_powera(pt), rel=1e-9)
    # powera loses the ICE's share of this step: at least what the generator was giving
    assert after.powera_W < before.powera_W - 0.9 * before.generator_power_W
    # the M50 pack's continuous rating (175 A, 110 kW limit) carries 30 kW alone
    assert after.power_shaft_W == pytest.approx(30e3)
    assert after.failures == (failure,)
    pt.repair(failure)
    settle(pt, 20.0, 30e3)
    assert pt.state(0.0).flow_case == "a"
    assert pt.powera_W == pytest.approx(before.powera_W, rel=0.02)
    assert pt.state(0.0).failures == ()


def test_ice_failure_during_regeneration_turns_e_into_f():
    pt = Powertrain(soc0_norm=0.5)
    settle(pt, 20.0, -20e3, 60.0)
    assert pt.flow_case == "e"
    pt.inject("ice")
    settle(pt, 0.5, -20e3, 60.0)
    assert pt.flow_case == "f"


def test_battery_string_loss_halves_the_battery_share_of_powera():
    # at SoC 0.3 the cells' current rating binds (above ~0.35 the pack's 110 kW limit does)
    pt = Powertrain(soc0_norm=0.3)
    settle(pt, 10.0, 200e3, 35.0, True)
    before = pt.state(0.0)
    assert before.flow_case == "c"
    dis_before = pt.battery.dis_max_W
    pt.inject("battery_string")
    settle(pt, 0.5, 200e3, 35.0, True)
    after = pt.state(0.5)
    assert pt.battery.strings == pt.p.battery.strings - 1
    # both strings were on their current limit: half the strings give half the power, a little
    # less for the doubled resistance
    assert pt.battery.dis_max_W < 0.55 * dis_before
    assert after.powera_W < before.powera_W - 0.4 * dis_before
    # the demand is beyond powera: the shaft gets it, short only of the ICE's last per cent of
    # its first-order approach to the rating that powera counts
    assert 0.99 * after.powera_W <= after.power_shaft_W <= after.powera_W
    assert after.flow_case == "c"
    assert after.soc_norm == pytest.approx(before.soc_norm, abs=0.01)  # same SoC, less capacity
    # at cruise the ICE carries the load and nothing changes but the margin
    pt.repair("battery_string")
    assert pt.battery.strings == pt.p.battery.strings


def test_string_loss_with_the_ice_failed_limits_the_shaft_power():
    pt = Powertrain(soc0_norm=0.9)
    pt.inject("ice")
    settle(pt, 2.0, 80e3)
    assert pt.flow_case == "d" and pt.power_shaft_W == pytest.approx(80e3)
    pt.inject("battery_string")
    settle(pt, 0.5, 80e3)
    assert pt.powera_W < 65e3  # one string's 87 A at ~700 V: ~61 kW DC
    assert pt.power_shaft_W == pytest.approx(pt.powera_W, rel=1e-6)
    assert pt.state(0.0).failures == ("ice", "battery_string")


def test_motor_derate_caps_powera_and_the_battery_share():
    pt = Powertrain(soc0_norm=0.75)
    settle(pt, 20.0, 150e3)
    assert pt.flow_case == "c"
    # the generator's 99.75 kW and the pack's 110 kW limit, through the motor's losses, held to
    # the motor's 200 kW rating
    assert 190e3 < pt.powera_W <= pt.p.motor.takeoff_W
    share_before = pt.battery_power_W
    pt.inject("motor_derate")
    settle(pt, 20.0, 150e3)
    limit = pt.p.motor.takeoff_W * pt.p.motor.derate_factor
    assert pt.powera_W == pytest.approx(limit)
    assert pt.power_shaft_W == pytest.approx(limit)
    # 100 kW at the shaft is 104 kW DC: the battery adds only what the generator lacks
    assert pt.battery_power_W == pytest.approx(pt.motor_power_W - pt.generator_power_W)
    assert pt.battery_power_W < 0.25 * share_before
    pt.repair("motor_derate")
    settle(pt, 5.0, 150e3)
    assert pt.power_shaft_W == pytest.approx(min(150e3, pt.powera_W))
    assert pt.powera_W > 190e3


def test_deep_motor_derate_makes_c_into_a():
    from dataclasses import replace

    from powertrain.params import PowertrainParams

    base = PowertrainParams()
    p = replace(base, motor=replace(base.motor, derate_factor=0.45))
    pt = Powertrain(p, soc0_norm=0.75)
    settle(pt, 20.0, 150e3)
    assert pt.flow_case == "c"
    pt.inject("motor_derate")
    settle(pt, 20.0, 150e3)
    assert pt.power_shaft_W == pytest.approx(90e3)
    assert pt.flow_case == "a"  # 90 kW at the shaft: the generator alone carries it


def test_empty_tank_stops_the_ice():
    pt = Powertrain(soc0_norm=0.75, fuel0_kg=0.005)
    settle(pt, 10.0, 60e3)
    assert pt.fuel_kg == 0.0
    assert pt.ice_available_W == 0.0
    assert pt.flow_case == "d"
    assert pt.powera_W == pytest.approx(battery_only_powera(pt), rel=1e-9)


def test_every_failure_lowers_powera_at_take_off():
    for failure in FAILURES:
        pt = Powertrain(soc0_norm=0.9)
        settle(pt, 10.0, 200e3, 35.0, True)
        before = pt.powera_W
        pt.inject(failure)
        settle(pt, DT, 200e3, 35.0, True)
        assert pt.powera_W < before * 0.9, failure


def test_unknown_failure_is_a_user_error_naming_it():
    pt = Powertrain()
    with pytest.raises(UserError, match=r"'wing'.*ice, generator, battery_string, motor_derate"):
        pt.inject("wing")
    with pytest.raises(UserError, match="'wing'"):
        pt.repair("wing")


def test_losing_the_only_string_leaves_the_generator_alone():
    from powertrain.params import BatteryParams, PowertrainParams

    pt = Powertrain(
        PowertrainParams(battery=BatteryParams(strings=1, cells_parallel=8)), soc0_norm=0.8
    )
    settle(pt, 20.0, 150e3)
    assert pt.flow_case == "c"
    pt.inject("battery_string")
    settle(pt, 1.0, 150e3)
    assert pt.battery.strings == 0
    assert pt.battery_power_W == 0.0
    assert pt.battery.stored_J() == 0.0
    assert pt.generator_power_W == pytest.approx(pt.motor_power_W)
    assert pt.flow_case == "a"
    m = pt.p.motor
    # the generator alone: its rating, short of the ICE's first-order approach to it
    assert pt.powera_W == pytest.approx(shaft_from_dc_W(pt.ice_available_W, m), rel=1e-4)
    assert pt.powera_W == pytest.approx(pt.power_shaft_W, rel=1e-6)
    assert abs(pt.audit().residual_rel) < 1e-6
