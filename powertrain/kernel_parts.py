"""The battery and the ICE of the compiled powertrain step (powertrain/kernel.py), on its arrays.

Each function is the numba translation, operation for operation and in the same order, of the
Python method named in its docstring (powertrain/battery.py, powertrain/ice.py), so that the
compiled step gives the same floats; `s` is the state array, `c` the constants (their layout:
powertrain/kernel_layout.py). Read the Python methods for the physics and its sources.
Not cached on their own: they are compiled into `kernel.step`, whose cache key covers this file.
"""

from __future__ import annotations

import math

import numpy as np

from cosim.contracts.jit import njit
from powertrain.kernel_layout import (
    BAT_A1,
    BAT_AMB,
    BAT_ARR,
    BAT_C1,
    BAT_C1_F,
    BAT_C2,
    BAT_CHEM_POWER_W,
    BAT_CHG_MAX_W,
    BAT_COOL,
    BAT_CURRENT_A,
    BAT_DIS_MAX_W,
    BAT_DT,
    BAT_E,
    BAT_FSOC_N,
    BAT_G1,
    BAT_HEAT_W,
    BAT_I_CHG,
    BAT_I_CONT,
    BAT_I_DIS,
    BAT_INV_MC,
    BAT_INV_T_REF,
    BAT_J0,
    BAT_J_DT,
    BAT_K_S,
    BAT_N_P,
    BAT_N_S,
    BAT_OCV_PACK_V,
    BAT_P_CHG,
    BAT_P_DIS,
    BAT_PEAK_AS,
    BAT_PEAK_BUDGET_AS,
    BAT_POWER_W,
    BAT_Q_AS,
    BAT_R0_OHM,
    BAT_R0_REF,
    BAT_R1_OHM,
    BAT_R1_REF,
    BAT_R_EFF,
    BAT_R_LIN,
    BAT_R_OCV,
    BAT_S_HI,
    BAT_S_LO,
    BAT_SN,
    BAT_SOC_MIN,
    BAT_SOC_NORM,
    BAT_STORED_DROP_J,
    BAT_T_D0,
    BAT_T_D1,
    BAT_TAB_N,
    BAT_TEMP_K,
    BAT_V1_V,
    BAT_V_MAX,
    BAT_V_MIN,
    BAT_VOLTAGE_V,
    ICE_A,
    ICE_CONT,
    ICE_DT,
    ICE_FAILED,
    ICE_FUEL_BURNED_KG,
    ICE_FUEL_KG,
    ICE_FUEL_POWER_W,
    ICE_IDLE_KG_S,
    ICE_INV_RATED,
    ICE_LHV,
    ICE_MODE,
    ICE_N,
    ICE_OVER_S,
    ICE_POWER_W,
    ICE_RATED,
    ICE_START_TIMER_S,
    ICE_STARTS,
    ICE_TAKEOFF_S,
    N_P,
    P_FUEL_LHV_J_KG,
    P_START_TIME_S,
    P_TAU_S,
)

OFF = 0.0
STARTING = 1.0
RUNNING = 2.0
OCV0 = N_P
"""The OCV table's first slot in `c`."""


@njit
def _fsoc0(s: np.ndarray) -> int:
    """The first slot of the resistance's SoC factors in `c` (after the OCV table)."""
    return OCV0 + int(s[BAT_TAB_N]) + 1


@njit
def uniform_table(c: np.ndarray, o: int, n: int, u: float) -> float:
    """The table c[o .. o + n] over u = 0 .. 1 in n equal steps, linear between its points and
    held at its ends (the Python side's `np.interp` on a uniform grid, in the same operations
    as `Battery.resistance_factor` and `Ice._burn`: x = u n, then c[i] + (c[i+1] - c[i]) (x - i))."""
    x = u * n
    if x <= 0.0:
        return c[o]
    if x >= n:
        return c[o + n]
    i = int(x)
    return c[o + i] + (c[o + i + 1] - c[o + i]) * (x - i)


@njit
def resistance_factor(s: np.ndarray, c: np.ndarray) -> float:
    """Battery.resistance_factor."""
    f = uniform_table(c, _fsoc0(s), int(s[BAT_FSOC_N]), s[BAT_SOC_NORM])
    arr = s[BAT_ARR]
    if arr:
        f *= math.exp(arr * (1.0 / s[BAT_TEMP_K] - s[BAT_INV_T_REF]))
    return f


@njit
def _segment(soc_norm: float, n: int) -> int:
    """battery._segment."""
    x = soc_norm * n
    if x <= 0.0:
        return 0
    if x >= n:
        return n - 1
    return int(x)


@njit
def _offset(c: np.ndarray, n: int, soc0: float, j0: int, j: int) -> float:
    """battery._offset (the OCV table t[k] is c[OCV0 + k])."""
    o = OCV0
    step = 1 if j0 > j else -1
    knot = (j + 1) / n if step == 1 else j / n
    dj = c[o + j + 1] - c[o + j]
    total = 0.0
    lo = knot
    for k in range(j + step, j0 + step, step):
        end = (k + 1) / n if step == 1 else k / n
        hi = soc0 if k == j0 else end
        mid = 0.5 * (lo + hi)
        diff = (
            (c[o + k] - c[o + j]) + (c[o + k + 1] - c[o + k]) * (mid * n - k) - dj * (mid * n - j)
        )
        total += (hi - lo) * diff
        lo = hi
    return total


@njit
def step_line(s: np.ndarray, c: np.ndarray, dt_s: float) -> None:
    """Battery._step_line."""
    o = OCV0
    n = int(s[BAT_TAB_N])
    x = s[BAT_SOC_NORM] * n
    if x <= 0.0:
        ocv = c[o]
        j = 0
    elif x >= n:
        ocv = c[o + n]
        j = n - 1
    else:
        j = int(x)
        ocv = c[o + j] + (c[o + j + 1] - c[o + j]) * (x - j)
    s[BAT_SN] = x
    if j != s[BAT_J0] or dt_s != s[BAT_J_DT]:
        s[BAT_J0] = j
        s[BAT_J_DT] = dt_s
        s[BAT_S_LO] = j if j > 0 else -math.inf
        s[BAT_S_HI] = j + 1 if j < n - 1 else math.inf
        s[BAT_K_S] = dt_s * n / s[BAT_Q_AS]
        slope = (c[o + j + 1] - c[o + j]) * n
        s[BAT_R_OCV] = s[BAT_N_S] * slope * dt_s / (2.0 * s[BAT_Q_AS])
    r_ocv = s[BAT_R_OCV]
    ocv_pack = s[BAT_N_S] * ocv
    s[BAT_OCV_PACK_V] = ocv_pack
    f = resistance_factor(s, c)
    r0 = s[BAT_R0_REF] * f
    r1 = s[BAT_R1_REF] * f
    s[BAT_R0_OHM] = r0
    s[BAT_R1_OHM] = r1
    tau = r1 * s[BAT_C1_F]
    a = math.exp(-dt_s / tau)
    s[BAT_A1] = a
    c1 = tau * (1.0 - a)
    s[BAT_C1] = c1
    s[BAT_C2] = 0.5 * tau * (1.0 - a * a)
    g = c1 / dt_s
    s[BAT_G1] = g
    s[BAT_DT] = dt_s
    e = ocv_pack - g * s[BAT_V1_V]
    s[BAT_E] = e
    r_lin = r0 + r1 * (1.0 - g)
    s[BAT_R_LIN] = r_lin
    s[BAT_R_EFF] = r_lin + r_ocv


@njit
def segment_line(
    s: np.ndarray, c: np.ndarray, j: int, j0: int, dt_s: float
) -> tuple[float, float, float]:
    """Battery._segment_line."""
    o = OCV0
    n = int(s[BAT_TAB_N])
    ns = s[BAT_N_S]
    q = s[BAT_Q_AS]
    soc0 = s[BAT_SOC_NORM]
    d = c[o + j + 1] - c[o + j]
    ocv_pack = ns * (c[o + j] + d * (soc0 * n - j))
    r_ocv = ns * d * n * dt_s / (2.0 * q)
    cc = ns * q * _offset(c, n, soc0, j0, j) / dt_s
    return ocv_pack, r_ocv, cc


@njit
def power_for_current_W(s: np.ndarray, c: np.ndarray, current_A: float) -> float:
    """Battery.power_for_current_W."""
    s1 = s[BAT_SN] - current_A * s[BAT_K_S]
    if s[BAT_S_LO] <= s1 < s[BAT_S_HI]:
        return current_A * (s[BAT_E] - s[BAT_R_EFF] * current_A)
    n = int(s[BAT_TAB_N])
    j = _segment(s1 / n, n)
    ocv_pack, r_ocv, cc = segment_line(s, c, j, int(s[BAT_J0]), s[BAT_DT])
    e = ocv_pack - s[BAT_G1] * s[BAT_V1_V]
    return cc + current_A * (e - (s[BAT_R_LIN] + r_ocv) * current_A)


@njit
def max_powers(s: np.ndarray, c: np.ndarray, e: float, r: float, dt_s: float) -> None:
    """Battery._max_powers."""
    temp = s[BAT_TEMP_K]
    t_d0 = s[BAT_T_D0]
    t_d1 = s[BAT_T_D1]
    if temp <= t_d0:
        f_t = 1.0
    elif temp >= t_d1:
        f_t = 0.0
    else:
        f_t = (t_d1 - temp) / (t_d1 - t_d0)
    soc = s[BAT_SOC_NORM]
    q = s[BAT_Q_AS]
    sn = s[BAT_SN]
    k_s = s[BAT_K_S]
    # discharge
    i_max = (s[BAT_I_DIS] if s[BAT_PEAK_AS] < s[BAT_PEAK_BUDGET_AS] else s[BAT_I_CONT]) * f_t
    i_v = (e - s[BAT_V_MIN]) / r
    if i_v < i_max:
        i_max = i_v
    i_soc = (soc - s[BAT_SOC_MIN]) * q / dt_s
    if i_soc < i_max:
        i_max = i_soc
    if i_max > 0.0:
        if s[BAT_S_LO] <= sn - i_max * k_s < s[BAT_S_HI]:
            pw = i_max * (e - r * i_max)
        else:
            pw = power_for_current_W(s, c, i_max)
        s[BAT_DIS_MAX_W] = pw if pw < s[BAT_P_DIS] else s[BAT_P_DIS]
    else:
        s[BAT_DIS_MAX_W] = 0.0
    # charge
    i_max = s[BAT_I_CHG] * f_t
    i_v = (s[BAT_V_MAX] - e) / r
    if i_v < i_max:
        i_max = i_v
    i_soc = (1.0 - soc) * q / dt_s
    if i_soc < i_max:
        i_max = i_soc
    if i_max > 0.0:
        if s[BAT_S_LO] <= sn + i_max * k_s < s[BAT_S_HI]:
            pw = i_max * (e + r * i_max)
        else:
            pw = -power_for_current_W(s, c, -i_max)
        s[BAT_CHG_MAX_W] = pw if pw < s[BAT_P_CHG] else s[BAT_P_CHG]
    else:
        s[BAT_CHG_MAX_W] = 0.0


@njit
def battery_limits(s: np.ndarray, c: np.ndarray, dt_s: float) -> None:
    """Battery.limits."""
    if s[BAT_N_P] == 0.0:
        s[BAT_DIS_MAX_W] = 0.0
        s[BAT_CHG_MAX_W] = 0.0
        s[BAT_E] = 0.0
        return
    step_line(s, c, dt_s)
    max_powers(s, c, s[BAT_E], s[BAT_R_EFF], dt_s)


@njit
def _across(
    s: np.ndarray, c: np.ndarray, power_W: float, dt_s: float, s1: float, i: float
) -> tuple[float, float, float, float, float, float]:
    """Battery._across."""
    n = int(s[BAT_TAB_N])
    j0 = int(s[BAT_J0])
    j1 = _segment(s1 / n, n)
    soc0 = s[BAT_SOC_NORM]
    q = s[BAT_Q_AS]
    e = s[BAT_E]
    r = s[BAT_R_EFF]
    ocv_pack = s[BAT_OCV_PACK_V]
    r_ocv = s[BAT_R_OCV]
    cc = 0.0
    passes = 0
    while j1 != j0 and passes < 8:
        passes += 1
        j = j1
        ocv_pack, r_ocv, cc = segment_line(s, c, j, j0, dt_s)
        e = ocv_pack - s[BAT_G1] * s[BAT_V1_V]
        r = s[BAT_R_LIN] + r_ocv
        pc = power_W - cc
        disc = e * e - 4.0 * r * pc
        if disc < 0.0:
            disc = 0.0
        i = 2.0 * pc / (e + math.sqrt(disc))
        j1 = _segment(soc0 - i * dt_s / q, n)
        if (j1 - j) * (j - j0) <= 0:
            break
    return i, e, r, ocv_pack, r_ocv, cc


@njit
def battery_step(s: np.ndarray, c: np.ndarray, power_W: float, dt_s: float) -> None:
    """Battery.step."""
    if s[BAT_N_P] == 0.0:
        s[BAT_CURRENT_A] = 0.0
        s[BAT_POWER_W] = 0.0
        s[BAT_HEAT_W] = 0.0
        s[BAT_CHEM_POWER_W] = 0.0
        s[BAT_STORED_DROP_J] = 0.0
        s[BAT_VOLTAGE_V] = 0.0
        return
    e = s[BAT_E]
    r = s[BAT_R_EFF]
    disc = e * e - 4.0 * r * power_W
    if disc < 0.0:
        disc = 0.0
    i = 2.0 * power_W / (e + math.sqrt(disc))
    soc0 = s[BAT_SOC_NORM]
    q = s[BAT_Q_AS]
    s1 = s[BAT_SN] - i * s[BAT_K_S]
    if s[BAT_S_LO] <= s1 < s[BAT_S_HI]:
        ocv_pack = s[BAT_OCV_PACK_V]
        r_ocv = s[BAT_R_OCV]
        cc = 0.0
    else:
        i, e, r, ocv_pack, r_ocv, cc = _across(s, c, power_W, dt_s, s1, i)
    v0 = s[BAT_V1_V]
    r0 = s[BAT_R0_OHM]
    r1 = s[BAT_R1_OHM]
    a = s[BAT_A1]
    s[BAT_CURRENT_A] = i
    s[BAT_POWER_W] = power_W
    s[BAT_VOLTAGE_V] = e - r * i + (cc / i if cc != 0.0 else 0.0)
    chem = cc + (ocv_pack - r_ocv * i) * i
    s[BAT_CHEM_POWER_W] = chem
    v_inf = r1 * i
    d0 = v0 - v_inf
    int_v1sq = v_inf * v_inf * dt_s + 2.0 * v_inf * d0 * s[BAT_C1] + d0 * d0 * s[BAT_C2]
    heat = r0 * i * i + int_v1sq / (r1 * dt_s)
    s[BAT_HEAT_W] = heat
    v1 = v_inf + d0 * a
    s[BAT_V1_V] = v1
    s[BAT_STORED_DROP_J] = chem * dt_s - 0.5 * s[BAT_C1_F] * (v1 - v0) * (v1 + v0)
    soc = soc0 - i * dt_s / q
    if soc < 0.0:
        soc = 0.0
    elif soc > 1.0:
        soc = 1.0
    s[BAT_SOC_NORM] = soc
    ic = s[BAT_I_CONT]
    if i > ic:
        s[BAT_PEAK_AS] += (i - ic) * dt_s
    elif s[BAT_PEAK_AS] > 0.0:
        o = s[BAT_PEAK_AS] - (ic - i) * dt_s
        s[BAT_PEAK_AS] = o if o > 0.0 else 0.0
    temp = s[BAT_TEMP_K]
    s[BAT_TEMP_K] = temp + dt_s * (heat - s[BAT_COOL] * (temp - s[BAT_AMB])) * s[BAT_INV_MC]


# ---------------------------------------------------------------------------------- the ICE
@njit
def ice_limit_W(s: np.ndarray) -> float:
    """Ice.limit_W."""
    return s[ICE_RATED] if s[ICE_OVER_S] < s[ICE_TAKEOFF_S] else s[ICE_CONT]


@njit
def _ice_a(s: np.ndarray, c: np.ndarray, dt_s: float) -> float:
    """The first-order factor of a step of dt_s (Ice._a, worked out when dt changes)."""
    if dt_s != s[ICE_DT]:
        s[ICE_DT] = dt_s
        s[ICE_A] = 1.0 - math.exp(-dt_s / c[P_TAU_S])
    return s[ICE_A]


@njit
def ice_reachable_W(s: np.ndarray, c: np.ndarray, dt_s: float) -> float:
    """Ice.reachable_W."""
    if s[ICE_MODE] != RUNNING or s[ICE_FAILED] != 0.0 or s[ICE_FUEL_KG] <= 0.0:
        return 0.0
    a = _ice_a(s, c, dt_s)
    lim = ice_limit_W(s)
    pw = s[ICE_POWER_W]
    p = pw + (lim - pw) * a
    return p if p < lim else lim


@njit
def _burn(s: np.ndarray, c: np.ndarray, power: float, dt_s: float) -> None:
    """Ice._burn (the BSFC table follows the SoC factors in `c`)."""
    o = _fsoc0(s) + int(s[BAT_FSOC_N]) + 1
    bsfc = uniform_table(c, o, int(s[ICE_N]), power * s[ICE_INV_RATED])
    rate = bsfc * power
    if rate < s[ICE_IDLE_KG_S]:
        rate = s[ICE_IDLE_KG_S]
    burn = rate * dt_s
    fuel = s[ICE_FUEL_KG]
    if burn >= fuel:
        frac = fuel / burn if burn > 0.0 else 0.0
        burn = fuel
        power *= frac
        s[ICE_MODE] = OFF
    s[ICE_FUEL_KG] = fuel - burn
    s[ICE_FUEL_BURNED_KG] += burn
    s[ICE_POWER_W] = power
    s[ICE_FUEL_POWER_W] = burn * s[ICE_LHV] / dt_s


@njit
def ice_step(s: np.ndarray, c: np.ndarray, on: bool, target_W: float, dt_s: float) -> None:
    """Ice.step."""
    if not on or s[ICE_FAILED] != 0.0 or s[ICE_FUEL_KG] <= 0.0:
        s[ICE_MODE] = OFF
        s[ICE_POWER_W] = 0.0
        s[ICE_FUEL_POWER_W] = 0.0
        s[ICE_START_TIMER_S] = 0.0
        if s[ICE_OVER_S] > 0.0:
            o = s[ICE_OVER_S] - dt_s
            s[ICE_OVER_S] = o if o > 0.0 else 0.0
        return
    mode = s[ICE_MODE]
    if mode == OFF:
        s[ICE_MODE] = mode = STARTING
        s[ICE_START_TIMER_S] = 0.0
        s[ICE_STARTS] += 1.0
    if mode == STARTING:
        s[ICE_START_TIMER_S] += dt_s
        if s[ICE_START_TIMER_S] >= c[P_START_TIME_S] - 1e-9:
            s[ICE_MODE] = RUNNING
        power = 0.0
    else:
        a = _ice_a(s, c, dt_s)
        rated = ice_limit_W(s)
        if target_W > rated:
            target_W = rated
        elif target_W < 0.0:
            target_W = 0.0
        pw = s[ICE_POWER_W]
        power = pw + (target_W - pw) * a
        if power > rated:
            power = rated
    _burn(s, c, power, dt_s)
    cont = s[ICE_CONT]
    if s[ICE_POWER_W] > cont:
        s[ICE_OVER_S] += dt_s
    elif s[ICE_OVER_S] > 0.0 and s[ICE_POWER_W] < 0.9 * cont:
        o = s[ICE_OVER_S] - dt_s
        s[ICE_OVER_S] = o if o > 0.0 else 0.0


@njit
def ice_curtail(s: np.ndarray, c: np.ndarray, power_W: float, dt_s: float) -> None:
    """Ice.curtail."""
    if power_W < s[ICE_POWER_W]:
        s[ICE_FUEL_KG] += s[ICE_FUEL_POWER_W] * dt_s / c[P_FUEL_LHV_J_KG]
        s[ICE_FUEL_BURNED_KG] -= s[ICE_FUEL_POWER_W] * dt_s / c[P_FUEL_LHV_J_KG]
        _burn(s, c, power_W if power_W > 0.0 else 0.0, dt_s)
