"""The motor as the aircraft applies it: shaft power to JSBSim's electric engine, torque-limited near 0 rpm."""

from __future__ import annotations

import math

import pytest

import aircraft.model
from aircraft.model import Aircraft
from powertrain.params import MotorParams

HP_W = 745.7  # JSBSim's electric engine: hptowatts


@pytest.fixture
def ac() -> Aircraft:
    return Aircraft()


def test_standstill_power_is_torque_limited(ac: Aircraft) -> None:
    m = MotorParams()
    omega = ac.propeller_rpm * 2 * math.pi / 60
    ac.step(200e3)
    assert ac.torque_limited
    assert ac.shaft_power_W == pytest.approx(m.max_torque_N_m * max(omega, 1.0))
    # JSBSim's engine delivered what the aircraft applied (throttle = P / rating)
    assert ac.property("propulsion/engine/power-hp") * HP_W == pytest.approx(
        ac.shaft_power_W, rel=1e-6
    )


def test_full_power_at_governed_rpm_and_torque_bounded(ac: Aircraft) -> None:
    m = MotorParams()
    torques = []
    for _ in range(600):
        ac.step(200e3)
        omega = ac.propeller_rpm * 2 * math.pi / 60
        torques.append(ac.shaft_power_W / max(omega, 1.0))
    assert max(torques) <= m.max_torque_N_m * 1.06  # rpm moves within a step
    assert ac.propeller_rpm == pytest.approx(2600, abs=30)
    assert ac.shaft_power_W == pytest.approx(200e3) and not ac.torque_limited


def test_power_above_the_rating_is_clipped(ac: Aircraft) -> None:
    for _ in range(600):
        ac.step(260e3)
    assert ac.shaft_power_W == pytest.approx(MotorParams().takeoff_W)
    assert ac.property("propulsion/engine/power-hp") * HP_W == pytest.approx(200e3, rel=1e-6)


def test_motor_params_are_checked() -> None:
    with pytest.raises(ValueError, match="max_torque_N_m"):
        MotorParams(max_torque_N_m=0.0)


def test_one_motor_definition_for_aircraft_and_powertrain() -> None:
    """The aircraft applies the powertrain's motor (rating, torque, regeneration cut-off)."""
    assert aircraft.model.MotorParams is MotorParams
    assert Aircraft().motor.regen_min_tas_m_s == MotorParams().regen_min_tas_m_s
