"""Battery pack against analytic solutions: coulomb counting under a constant current, the RC
pair's step response exp(-t/tau), the terminal voltage, the heating of the lumped thermal mass,
the stored-energy integral, a step across points of the OCV table booking exactly the OCV
integral, the resistance's SoC table and Arrhenius law, and the limits (voltage window, current
ratings with the peak budget, power, SoC window)."""

from __future__ import annotations

import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from powertrain.battery import Battery, cell_energy_V, cell_ocv_V
from powertrain.ocv import cell_ocv_V as chen_ocv_V
from powertrain.params import BatteryParams


def flat(**kw) -> BatteryParams:
    """The default pack with resistances independent of SoC and temperature (analytic checks)."""
    return BatteryParams(resistance_soc_factor=(1.0, 1.0), resistance_activation_K=0.0, **kw)


def run_constant_current(bat: Battery, current_A: float, seconds: float, dt_s: float) -> None:
    for _ in range(round(seconds / dt_s)):
        bat.limits(dt_s)
        bat.step(bat.power_for_current_W(current_A), dt_s)


@pytest.mark.parametrize("dt_s", [1 / 120, 0.05, 1.0])
def test_soc_under_constant_current_is_linear(dt_s):
    p = BatteryParams()
    bat = Battery(p, 0.9)
    current = 80.0  # 2 C on the 40 Ah pack
    seconds = 600.0
    run_constant_current(bat, current, seconds, dt_s)
    q_As = p.capacity_Ah * 3600.0
    assert bat.current_A == pytest.approx(current, rel=1e-12)
    assert bat.soc_norm == pytest.approx(0.9 - current * seconds / q_As, abs=1e-9)


def test_charging_soc_rises_at_the_analytic_rate():
    p = BatteryParams()
    bat = Battery(p, 0.3)
    run_constant_current(bat, -40.0, 900.0, 0.1)
    assert bat.soc_norm == pytest.approx(0.3 + 40.0 * 900.0 / (p.capacity_Ah * 3600.0), abs=1e-9)


@pytest.mark.parametrize("dt_s", [1 / 120, 0.5])
def test_rc_step_response_follows_exp(dt_s):
    p = flat()
    bat = Battery(p, 0.6)
    current = 60.0
    r1 = p.cells_series * p.r1_cell_ohm / (p.cells_parallel * p.strings)
    r0 = p.cells_series * p.r0_cell_ohm / (p.cells_parallel * p.strings)
    t = 0.0
    q_As = p.capacity_Ah * 3600.0
    for _ in range(round(3 * p.tau1_s / dt_s)):
        bat.limits(dt_s)
        bat.step(bat.power_for_current_W(current), dt_s)
        t += dt_s
        v1_ref = r1 * current * (1.0 - math.exp(-t / p.tau1_s))
        assert bat.v1_V == pytest.approx(v1_ref, rel=1e-9, abs=1e-12)
    # mean terminal voltage of the step just taken: OCV (the published fit) at its middle SoC,
    # the RC voltage's analytic mean over the step, the R0 drop
    t_prev = t - dt_s
    soc_mid = 0.6 - current * (t_prev + 0.5 * dt_s) / q_As
    tau = p.tau1_s
    v1_mean = r1 * current * (1.0 - tau / dt_s * (math.exp(-t_prev / tau) - math.exp(-t / tau)))
    v_ref = p.cells_series * chen_ocv_V(soc_mid) - v1_mean - r0 * current
    assert bat.voltage_V == pytest.approx(v_ref, abs=0.01)


def test_rc_relaxes_after_the_current_stops():
    p = flat()
    bat = Battery(p, 0.6)
    run_constant_current(bat, 60.0, 100.0, 0.01)
    v1_0 = bat.v1_V
    run_constant_current(bat, 0.0, p.tau1_s, 0.01)
    assert bat.v1_V == pytest.approx(v1_0 * math.exp(-1.0), rel=1e-9)


def test_heating_matches_the_integral_of_joule_losses():
    """No cooling: the temperature rise is the analytic integral of R0 i^2 + v1^2 / R1 over m c."""
    p = flat(cooling_W_K=0.0)
    bat = Battery(p, 0.9)
    current, seconds, tau = 50.0, 120.0, p.tau1_s
    run_constant_current(bat, current, seconds, 0.005)
    n_p = p.cells_parallel * p.strings
    r0 = p.cells_series * p.r0_cell_ohm / n_p
    r1 = p.cells_series * p.r1_cell_ohm / n_p
    e = math.exp(-seconds / tau)
    heat_J = r0 * current**2 * seconds + r1 * current**2 * (
        seconds - 2.0 * tau * (1.0 - e) + 0.5 * tau * (1.0 - e * e)
    )
    rise_ref = heat_J / p.thermal_mass_J_K
    assert bat.temp_K - p.ambient_K == pytest.approx(rise_ref, rel=1e-9)


def test_cooling_settles_at_heat_over_conductance():
    p = BatteryParams()
    bat = Battery(p, 0.5)
    bat.temp_K = p.ambient_K + 10.0
    dt = 1.0
    tau_th = p.thermal_mass_J_K / p.cooling_W_K
    for _ in range(600):
        bat.limits(dt)
        bat.step(0.0, dt)
    assert bat.temp_K - p.ambient_K == pytest.approx(10.0 * math.exp(-600.0 / tau_th), rel=0.01)


def test_stored_energy_is_the_ocv_integral():
    p = BatteryParams()
    # trapezoid integral of the published OCV fit on a fine grid
    n = 4000
    ref = sum(0.5 * (chen_ocv_V(i / n) + chen_ocv_V((i + 1) / n)) / n for i in range(int(0.8 * n)))
    assert cell_energy_V(0.8) == pytest.approx(ref, rel=2e-4)
    bat = Battery(p, 1.0)
    full = bat.stored_J()
    # about the nominal 3.63 V x 40 Ah x 180 = 26.1 kWh (the mean OCV is near the nominal)
    assert full == pytest.approx(p.nominal_energy_J, rel=0.03)
    assert cell_ocv_V(0.5) == pytest.approx(chen_ocv_V(0.5), abs=2e-3)


def test_voltage_window_limits_the_current():
    p = BatteryParams(i_discharge_max_cell_A=1000.0, p_discharge_max_W=1e9)
    bat = Battery(p, 0.1)
    dt = 0.01
    bat.limits(dt)
    # at the discharge limit the terminal voltage sits on the cut-off
    bat.step(bat.dis_max_W, dt)
    assert bat.voltage_V == pytest.approx(p.cells_series * p.v_min_cell_V, rel=1e-6)
    p2 = BatteryParams(i_charge_max_cell_A=1000.0, p_charge_max_W=1e9)
    bat2 = Battery(p2, 0.97)
    bat2.limits(dt)
    bat2.step(-bat2.chg_max_W, dt)
    assert bat2.voltage_V == pytest.approx(p2.cells_series * p2.v_max_cell_V, rel=1e-6)


def test_current_and_power_limits():
    p = BatteryParams()
    i_lim = p.i_discharge_cont_cell_A * p.cells_parallel * p.strings
    # the pack is sized so the power limit binds on a charged pack ...
    bat = Battery(p, 1.0)
    bat.limits(0.01)
    assert bat.dis_max_W == pytest.approx(p.p_discharge_max_W)
    assert bat.power_for_current_W(i_lim) > p.p_discharge_max_W
    # ... and the M50's continuous rating binds without it, or once the SoC is low
    bat = Battery(BatteryParams(p_discharge_max_W=1e9), 1.0)
    bat.limits(0.01)
    assert bat.dis_max_W == pytest.approx(bat.power_for_current_W(i_lim))
    bat = Battery(p, 0.2)
    bat.limits(0.01)
    i_lim = p.i_discharge_max_cell_A * p.cells_parallel * p.strings
    assert bat.dis_max_W == pytest.approx(bat.power_for_current_W(i_lim))  # the current limit
    assert bat.dis_max_W < p.p_discharge_max_W


def test_soc_window_limits():
    p = BatteryParams()
    bat = Battery(p, p.soc_min_norm)
    bat.limits(0.01)
    assert bat.dis_max_W == 0.0
    assert bat.chg_max_W > 0.0
    bat = Battery(p, 1.0)
    bat.limits(0.01)
    assert bat.chg_max_W == 0.0
    # a current that would cross the cut-off within the step is held to reach it exactly
    bat = Battery(p, p.soc_min_norm + 1e-6)
    bat.limits(1.0)
    bat.step(bat.dis_max_W, 1.0)
    assert bat.soc_norm == pytest.approx(p.soc_min_norm, abs=1e-12)


def test_thermal_derating():
    p = BatteryParams()
    bat = Battery(p, 0.5)
    bat.temp_K = 0.5 * (p.derate_start_K + p.derate_end_K)
    bat.limits(0.01)
    half = bat.dis_max_W
    i_half = 0.5 * p.i_discharge_max_cell_A * p.cells_parallel * p.strings
    assert half == pytest.approx(min(bat.power_for_current_W(i_half), p.p_discharge_max_W))
    bat.temp_K = p.derate_end_K
    bat.limits(0.01)
    assert bat.dis_max_W == 0.0 and bat.chg_max_W == 0.0


def test_string_loss_halves_capacity_and_doubles_resistance():
    p = BatteryParams()
    bat = Battery(p, 0.8)
    e_full = bat.stored_J()
    r0 = bat.r0_ohm
    isolated = bat.disconnect_string()
    assert isolated == pytest.approx(e_full / p.strings)
    assert bat.r0_ohm == pytest.approx(r0 * p.strings / (p.strings - 1))
    assert bat.q_As == pytest.approx(p.cell_capacity_Ah * 3600 * p.cells_parallel * (p.strings - 1))


def test_resistance_follows_the_soc_table_and_arrhenius():
    p = BatteryParams()
    n_ratio = p.cells_series / (p.cells_parallel * p.strings)
    bat = Battery(p, 0.25)  # between the 0.2 and 0.3 table points
    bat.limits(0.01)
    f = 0.5 * (p.resistance_soc_factor[2] + p.resistance_soc_factor[3])
    assert bat.r0_ohm == pytest.approx(n_ratio * p.r0_cell_ohm * f, rel=1e-12)
    assert bat.r1_ohm == pytest.approx(n_ratio * p.r1_cell_ohm * f, rel=1e-12)
    bat = Battery(p, 0.5)
    bat.temp_K = 313.15
    bat.limits(0.01)
    arr = math.exp(p.resistance_activation_K * (1 / 313.15 - 1 / p.resistance_ref_K))
    assert bat.r0_ohm == pytest.approx(n_ratio * p.r0_cell_ohm * arr, rel=1e-12)
    assert arr < 0.85  # warmer, less resistance


def test_rc_capacitance_is_fixed_so_tau_follows_r1():
    """Held at a SoC where the factor is 1.337, the RC pair relaxes with tau1 x 1.337."""
    p = BatteryParams(resistance_activation_K=0.0)
    bat = Battery(p, 0.05)
    bat.v1_V = 1.0
    dt = 0.01
    steps = 1000
    for _ in range(steps):
        bat.limits(dt)
        bat.step(0.0, dt)
    tau = p.tau1_s * p.resistance_soc_factor[0]
    assert bat.v1_V == pytest.approx(math.exp(-steps * dt / tau), rel=1e-9)


def test_peak_current_budget():
    """A peak rating above the continuous one is available for its time, then the continuous."""
    p = BatteryParams(
        i_discharge_cont_cell_A=7.28, i_discharge_max_cell_A=15.0, p_discharge_max_W=1e9
    )
    n_p = p.cells_parallel * p.strings
    bat = Battery(p, 0.8)
    dt = 0.1
    t = 0.0
    while True:
        bat.limits(dt)
        if bat.power_for_current_W(15.0 * n_p) > bat.dis_max_W * (1 + 1e-9):
            break
        bat.step(bat.power_for_current_W(15.0 * n_p), dt)
        t += dt
    assert t == pytest.approx(p.discharge_peak_time_s, abs=dt + 1e-9)
    assert bat.dis_max_W == pytest.approx(bat.power_for_current_W(7.28 * n_p))


def _chemical_J(bat: Battery, soc0: float, soc1: float) -> float:
    """The OCV integral between two SoCs, pack level (independent of the step's own figures)."""
    return (cell_energy_V(soc0) - cell_energy_V(soc1)) * bat.q_As * bat.n_s


N_TABLE = 500  # segments of the OCV table (powertrain/data)


@pytest.mark.parametrize(
    ("soc0", "frac", "dt_s"),
    [
        (0.5, 0.9, 0.05),  # discharging from a table point (the case that broke the old audit)
        (0.5 - 1e-9, -0.9, 0.05),  # charging up across it
        # across one table point (1 s at the M50's 1.45 C / 0.7 C moves 0.19 / 0.09 of a segment)
        (0.5 + 0.1 / N_TABLE, 0.95, 1.0),
        (0.5 - 0.05 / N_TABLE, -0.95, 1.0),
        (0.5 + 0.3 / N_TABLE, 0.95, 10.0),  # across several in one step
        (0.21, 0.9, 10.0),
        (0.97, -0.9, 10.0),
    ],
)
def test_step_across_table_points_books_the_ocv_integral(soc0, frac, dt_s):
    p = BatteryParams()
    bat = Battery(p, soc0)
    bat.limits(dt_s)
    power = frac * (bat.dis_max_W if frac > 0 else bat.chg_max_W)
    s0 = bat.soc_norm
    v0 = bat.v1_V
    bat.step(power, dt_s)
    lo, hi = sorted((s0 * N_TABLE, bat.soc_norm * N_TABLE))
    assert math.ceil(lo) <= math.floor(hi) and lo < hi  # a table point lies on the way
    chem = _chemical_J(bat, s0, bat.soc_norm)
    # the chemical energy the step books is the OCV integral over the SoC it moved (the
    # reference, a difference of two integrals from SoC 0, carries the store's rounding)
    store = bat.stored_J()
    assert bat.chem_power_W * dt_s == pytest.approx(chem, rel=1e-12, abs=1e-14 * store)
    # terminal energy + the resistors' heat + the capacitors' gain = the chemical energy
    c1 = p.tau1_s / (p.cells_series * p.r1_cell_ohm / bat.n_p)  # fixed (tau follows R1)
    d_cap = 0.5 * c1 * (bat.v1_V**2 - v0**2)
    assert (power + bat.heat_W) * dt_s + d_cap == pytest.approx(chem, rel=1e-12, abs=1e-14 * store)
    assert bat.stored_drop_J == pytest.approx(chem - d_cap, rel=1e-12, abs=1e-14 * store)
    # the terminal power is the one asked for, and power_for_current_W agrees with the step
    assert bat.voltage_V * bat.current_A == pytest.approx(power, rel=1e-12)


@settings(max_examples=300, deadline=None)
@given(
    soc0=st.floats(min_value=0.0, max_value=1.0),
    frac=st.floats(min_value=-1.0, max_value=1.0),
    dt_s=st.sampled_from((1 / 1000, 1 / 120, 0.05, 1.0, 10.0)),
    steps=st.integers(min_value=1, max_value=20),
)
@example(soc0=0.5, frac=0.14, dt_s=0.05, steps=3)
def test_stored_drop_booked_by_steps_is_the_stored_energy_drop(soc0, frac, dt_s, steps):
    """Whatever the SoC and power, the drops the steps book add up to the drop of the OCV
    integral and the capacitors' energy (to the rounding of the ~95 MJ store, 1e-14 of it; the
    1e-12 J floor is for subnormal powers)."""
    p = BatteryParams()
    bat = Battery(p, soc0)
    e0 = bat.stored_J()
    booked = 0.0
    moved = 0.0
    for _ in range(steps):
        bat.limits(dt_s)
        power = frac * (bat.dis_max_W if frac > 0 else bat.chg_max_W)
        bat.step(power, dt_s)
        booked += bat.stored_drop_J
        moved += abs(bat.stored_drop_J)
        assert (power + bat.heat_W) * dt_s == pytest.approx(bat.stored_drop_J, rel=1e-12, abs=1e-9)
    assert abs((e0 - bat.stored_J()) - booked) <= 1e-14 * e0 + 1e-12 * moved + 1e-12
