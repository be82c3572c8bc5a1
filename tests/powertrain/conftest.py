"""Shared fixtures for the powertrain tests: `checked_step`, an independent check of one step's balance."""

from __future__ import annotations

import math

import pytest

from powertrain.model import Powertrain
from powertrain.ocv import cell_ocv_V


def checked_step(
    pt: Powertrain, dt_s: float, powerd_W: float, tas_m_s: float, on_ground: bool
) -> float:
    """Step once and check the DC-bus and component balances from independent formulas.

    Returns the relative residual of the whole-system balance: fuel power + battery chemical
    power = shaft power + every loss, each loss from its own law (motor polynomial, generator
    efficiency, R0 and the RC pair's exact solution, chemical power from the Chen et al. OCV
    fit rather than the model's table).
    """
    bat = pt.battery
    soc0 = bat.soc_norm
    v1_0 = bat.v1_V
    n_s = bat.n_s
    pt.step(dt_s, powerd_W, tas_m_s, on_ground)
    p = pt.p
    # the step's resistances (held over it), and tau = R1 C1 with the pack's fixed C1
    r0 = bat.r0_ohm
    r1 = bat.r1_ohm
    bp = p.battery
    c1 = bp.tau1_s / (bp.cells_series * bp.r1_cell_ohm / bat.n_p)
    shaft = pt.power_shaft_W
    mdc = pt.motor_power_W
    gen = pt.generator_power_W
    b = pt.battery_power_W
    i = bat.current_A
    k1, k2 = p.motor.loss_k1, p.motor.loss_k2_per_W
    p0 = p.motor.loss_p0_W if shaft != 0.0 else 0.0  # the no-load loss while the drive runs
    motor_loss = p0 + k1 * abs(shaft) + k2 * shaft * shaft
    gen_loss = pt.ice_power_W * (1.0 - p.ice.generator_efficiency)
    # the OCV at the step's middle SoC (the step's mean OCV for a held current)
    ocv = n_s * cell_ocv_V(0.5 * (soc0 + bat.soc_norm))
    # the RC voltage's mean over the step, from its exact exponential solution
    tau = r1 * c1
    v_inf = r1 * i
    v1_mean = v_inf + (v1_0 - v_inf) * tau * (1.0 - math.exp(-dt_s / tau)) / dt_s
    bat_loss = r0 * i * i + v1_mean * i
    chem = ocv * i
    fuel = pt.ice.fuel_power_W
    ice_loss = fuel - pt.ice_power_W
    sources = fuel + chem
    sinks = shaft + ice_loss + gen_loss + motor_loss + bat_loss
    scale = max(abs(fuel) + abs(chem) + abs(shaft), 1.0)
    # the bus itself: generator + battery = motor DC input
    assert abs(gen + b - mdc) <= 1e-3 * max(abs(mdc), abs(gen), abs(b), 1.0)
    # the motor's DC power is its shaft power plus its losses
    assert abs(mdc - (shaft + motor_loss)) <= 1e-3 * max(abs(mdc), 1.0)
    return (sources - sinks) / scale


@pytest.fixture(scope="session")
def step_checked():
    """`checked_step` as a fixture (test modules cannot import each other here)."""
    return checked_step
