"""The compiled `Powertrain.step`: the whole step of powertrain/model.py on float64 arrays.

`step(s, c, dt_s, powerd_W, tas_m_s, on_ground, air_density_kg_m3)` advances the powertrain
by one step, as `Powertrain.step` (powertrain/model.py) does with the default
`RuleBasedStrategy`, on the state array `s` and the constants `c` (their layout:
powertrain/kernel_layout.py; powertrain/compiled.py packs them from the Python objects and
makes those objects views on `s`). Every function here is the numba translation, operation for
operation and in the same order, of the Python method its docstring names, so that the floats
are the same (scripts/powertrain_equivalence.py --python-path holds them so); the Python
classes stay the readable, sourced model. The battery and the ICE: powertrain/kernel_parts.py.

Compiled once with one signature (float64 scalars, a bool) and cached on disk (`cache=True`):
the cache is keyed by the digest of this file, kernel_parts.py and kernel_layout.py (numba's
own check looks at this file only: its contents in numba 0.68, its timestamp in older
releases), so an edit of any of them compiles afresh. The helpers are not cached on their own:
`step`'s cached code holds them. `load()` compiles or loads it and says how long that took (a
benchmark calls it before its timing).
"""

from __future__ import annotations

import hashlib
import math
import os
import time

import numpy as np

from cosim.contracts.jit import njit
from powertrain.kernel_layout import (
    BAT_CHG_MAX_W,
    BAT_DIS_MAX_W,
    BAT_HEAT_W,
    BAT_SOC_NORM,
    BAT_STORED_DROP_J,
    ICE_FAILED,
    ICE_FUEL_KG,
    ICE_FUEL_POWER_W,
    ICE_POWER_W,
    P_BATTERY_ONLY_MAX_W,
    P_CHARGE_POWER_W,
    P_ICE_OFF_SOC_NORM,
    P_ICE_ON_SOC_NORM,
    P_ICE_START_LOAD_W,
    P_LOSS_K1,
    P_LOSS_K2_PER_W,
    P_LOSS_P0_W,
    P_REGEN_MIN_TAS_M_S,
    P_REGEN_THRESHOLD_W,
    P_TARGET_SOC_NORM,
    PT_AVAIL_DC_W,
    PT_AVAIL_SHAFT_W,
    PT_B_BAT_LOSS,
    PT_B_BAT_OUT,
    PT_B_FUEL,
    PT_B_GEN_LOSS,
    PT_B_GEN_OUT,
    PT_B_ICE_LOSS,
    PT_B_MOTOR_LOSS,
    PT_B_REGEN,
    PT_B_SHAFT_NET,
    PT_B_SHAFT_OUT,
    PT_B_STORED,
    PT_BATTERY_POWER_W,
    PT_BUDGET_J,
    PT_CONT_W,
    PT_EPS,
    PT_ETA,
    PT_FLOW_CASE,
    PT_GEN_FAILED,
    PT_GEN_RATED_W,
    PT_GENERATOR_POWER_W,
    PT_ICE_AVAILABLE_W,
    PT_ICE_CONT_DC_W,
    PT_LOAD_SHAFT_W,
    PT_LOAD_W,
    PT_MOTOR_LIMIT_W,
    PT_MOTOR_POWER_W,
    PT_OVERLOAD_J,
    PT_POWER_SHAFT_W,
    PT_POWERA_W,
    PT_POWERD_W,
    PT_REGEN_AVAILABLE_W,
    PT_REGEN_CAP_W,
    PT_STEPS,
    PT_SUS_DC_W,
    PT_SUS_LIM_W,
    PT_TAKEOFF_W,
    PT_TIME_S,
    PT_WINDMILL_K,
    ST_ON,
)
from powertrain.kernel_parts import (
    battery_limits,
    battery_step,
    ice_curtail,
    ice_limit_W,
    ice_reachable_W,
    ice_step,
)

SOURCES = ("kernel.py", "kernel_parts.py", "kernel_layout.py")
"""The files compiled into `step` (its cache key is their digest)."""


def sources_sha256() -> str:
    here = os.path.dirname(os.path.abspath(__file__))
    h = hashlib.sha256()
    for name in SOURCES:
        with open(os.path.join(here, name), "rb") as f:
            h.update(f.read())
    return h.hexdigest()


# ---------------------------------------------------------------------------------- the motor
@njit
def dc_from_shaft_W(shaft_W: float, c: np.ndarray) -> float:
    """motor.dc_from_shaft_W."""
    if shaft_W == 0.0:
        return 0.0
    p0 = c[P_LOSS_P0_W]
    k1 = c[P_LOSS_K1]
    k2 = c[P_LOSS_K2_PER_W]
    if shaft_W > 0.0:
        return shaft_W + p0 + k1 * shaft_W + k2 * shaft_W * shaft_W
    x = -shaft_W
    return -(x - p0 - k1 * x - k2 * x * x)


@njit
def shaft_from_dc_W(dc_W: float, c: np.ndarray) -> float:
    """motor.shaft_from_dc_W."""
    k1 = c[P_LOSS_K1]
    k2 = c[P_LOSS_K2_PER_W]
    p0 = c[P_LOSS_P0_W]
    if dc_W >= 0.0:
        y = dc_W - p0
        if y <= 0.0:
            return 0.0
        b = 1.0 + k1
        if k2 == 0.0:
            return y / b
        return 2.0 * y / (b + math.sqrt(b * b + 4.0 * k2 * y))
    y = p0 - dc_W
    b = 1.0 - k1
    if k2 == 0.0:
        return -y / b
    disc = b * b - 4.0 * k2 * y
    if disc < 0.0:
        disc = 0.0
    return -2.0 * y / (b + math.sqrt(disc))


# ------------------------------------------------------------------------------- the strategy
@njit
def rule_decide(
    s: np.ndarray,
    c: np.ndarray,
    powerd_W: float,
    load_W: float,
    soc_norm: float,
    ice_available_W: float,
    charge_max_W: float,
    regen_max_W: float,
) -> tuple[bool, float, float]:
    """RuleBasedStrategy.decide (its latch `_on` is s[ST_ON])."""
    if powerd_W < c[P_REGEN_THRESHOLD_W]:
        shaft = (
            powerd_W if -powerd_W < regen_max_W else (-regen_max_W if regen_max_W > 0.0 else 0.0)
        )
        base = 0.0
    else:
        shaft = powerd_W if powerd_W > 0.0 else 0.0
        base = load_W if load_W > 0.0 else 0.0
    if ice_available_W <= 0.0:
        s[ST_ON] = 0.0
        return False, 0.0, shaft
    on = s[ST_ON] != 0.0
    if on:
        if soc_norm >= c[P_ICE_OFF_SOC_NORM] and base <= c[P_BATTERY_ONLY_MAX_W]:
            on = False
    elif base > c[P_ICE_START_LOAD_W] or soc_norm < c[P_ICE_ON_SOC_NORM]:
        on = True
    s[ST_ON] = 1.0 if on else 0.0
    if not on:
        return False, 0.0, shaft
    setpoint = base
    if soc_norm < c[P_TARGET_SOC_NORM]:
        room = charge_max_W + load_W if load_W < 0.0 else charge_max_W
        if room > 0.0:
            cp = c[P_CHARGE_POWER_W]
            setpoint += cp if cp < room else room
    if setpoint > ice_available_W:
        setpoint = ice_available_W
    return True, setpoint, shaft


# --------------------------------------------------------------------------- the powertrain
@njit
def _regen_W(
    s: np.ndarray, c: np.ndarray, tas_m_s: float, on_ground: bool, chg_max: float, rho: float
) -> float:
    """Powertrain._regen_W (`rho` already the default when none was given)."""
    if on_ground or tas_m_s < c[P_REGEN_MIN_TAS_M_S]:
        regen = 0.0
    else:
        regen = s[PT_WINDMILL_K] * rho * tas_m_s * tas_m_s * tas_m_s
        cap = s[PT_REGEN_CAP_W]
        if regen > cap:
            regen = cap
        if regen > chg_max:
            x = -shaft_from_dc_W(-chg_max, c) if chg_max > 0.0 else 0.0
            if regen > x:
                regen = x
        if regen > 0.0 and dc_from_shaft_W(-regen, c) >= 0.0:
            regen = 0.0
    s[PT_REGEN_AVAILABLE_W] = regen
    return regen


@njit
def _ice_and_powera(s: np.ndarray, c: np.ndarray, dt_s: float, dis_max: float, lim: float) -> float:
    """Powertrain._ice_and_powera."""
    eta = s[PT_ETA]
    gen_rated = s[PT_GEN_RATED_W]
    if s[PT_GEN_FAILED] != 0.0 or s[ICE_FAILED] != 0.0 or s[ICE_FUEL_KG] <= 0.0:
        ice_avail = 0.0
        ice_now = 0.0
    else:
        ice_avail = ice_limit_W(s) * eta
        if ice_avail > gen_rated:
            ice_avail = gen_rated
        ice_now = ice_reachable_W(s, c, dt_s) * eta
        if ice_now > gen_rated:
            ice_now = gen_rated
    s[PT_ICE_AVAILABLE_W] = ice_avail
    dc = ice_now + dis_max
    s[PT_AVAIL_DC_W] = dc
    avail = shaft_from_dc_W(dc, c)
    s[PT_AVAIL_SHAFT_W] = avail
    s[PT_POWERA_W] = avail if avail < lim else lim
    s[PT_SUS_DC_W] = (s[PT_ICE_CONT_DC_W] if ice_avail > 0.0 else 0.0) + dis_max
    s[PT_SUS_LIM_W] = s[PT_CONT_W]
    return ice_avail


@njit
def _decide(
    s: np.ndarray,
    c: np.ndarray,
    powerd_W: float,
    ice_avail: float,
    dis_max: float,
    chg_max: float,
    lim: float,
    regen: float,
) -> tuple[bool, float, float]:
    """Powertrain._decide with the default strategy."""
    if powerd_W >= 0.0:
        dc = ice_avail + dis_max
        full = s[PT_AVAIL_SHAFT_W] if dc == s[PT_AVAIL_DC_W] else shaft_from_dc_W(dc, c)
        if full > lim:
            full = lim
        x = powerd_W if powerd_W < full else full
    else:
        x = powerd_W if -powerd_W < regen else -regen
    s[PT_LOAD_SHAFT_W] = x
    load = dc_from_shaft_W(x, c)
    s[PT_LOAD_W] = load
    on, gen_sp, shaft = rule_decide(
        s, c, powerd_W, load, s[BAT_SOC_NORM], ice_avail, chg_max, regen
    )
    if shaft != shaft:
        shaft = 0.0
    top = powerd_W if powerd_W > 0.0 else 0.0
    powera = s[PT_POWERA_W]
    if top > powera:
        top = powera
    if shaft > top:
        shaft = top
    elif shaft < -regen:
        shaft = -regen if regen > 0.0 else 0.0
    return on, gen_sp, shaft


@njit
def _dc_bus(
    s: np.ndarray,
    c: np.ndarray,
    dt_s: float,
    shaft: float,
    gen: float,
    mdc: float,
    dis_max: float,
    chg_max: float,
) -> tuple[float, float, float, float]:
    """Powertrain._dc_bus."""
    eta = s[PT_ETA]
    b = mdc - gen
    if b > dis_max:
        mdc = gen + dis_max
        shaft = shaft_from_dc_W(mdc, c)
        if shaft == 0.0:
            mdc = 0.0
        b = mdc - gen
    elif b < -chg_max:
        g = mdc + chg_max
        if g < 0.0:
            g = 0.0
        if g < gen:
            ice_curtail(s, c, g / eta, dt_s)
            gen = s[ICE_POWER_W] * eta
        b = mdc - gen
        if b < -chg_max:
            mdc = gen - chg_max
            shaft = shaft_from_dc_W(mdc, c)
            if shaft == 0.0:
                mdc = 0.0
            b = mdc - gen
    return shaft, gen, mdc, b


@njit
def _book(s: np.ndarray, dt_s: float, shaft: float, gen: float, mdc: float, b: float) -> None:
    """Powertrain._book."""
    fuel_p = s[ICE_FUEL_POWER_W]
    ice_p = s[ICE_POWER_W]
    s[PT_B_FUEL] += fuel_p * dt_s
    s[PT_B_ICE_LOSS] += (fuel_p - ice_p) * dt_s
    s[PT_B_GEN_LOSS] += (ice_p - gen) * dt_s
    s[PT_B_GEN_OUT] += gen * dt_s
    s[PT_B_MOTOR_LOSS] += (mdc - shaft) * dt_s
    s[PT_B_BAT_LOSS] += s[BAT_HEAT_W] * dt_s
    s[PT_B_STORED] += s[BAT_STORED_DROP_J]
    s[PT_B_BAT_OUT] += b * dt_s
    s[PT_B_SHAFT_NET] += shaft * dt_s
    if shaft >= 0.0:
        s[PT_B_SHAFT_OUT] += shaft * dt_s
    else:
        s[PT_B_REGEN] -= shaft * dt_s


@njit
def _flow_case(eps: float, mdc: float, gen: float, b: float) -> int:
    """Powertrain._flow_case as the index of FLOW_CASES ("", a ... f)."""
    if mdc > eps:
        if gen > eps:
            return 2 if b < -eps else (3 if b > eps else 1)
        return 4 if b > eps else 0
    if mdc < -eps:
        return 5 if gen > eps else 6
    return 0


def _build_step(sources_key: int):
    """The compiled step, its cache keyed by `sources_key` (see `sources_sha256`)."""

    @njit("void(f8[::1], f8[::1], f8, f8, f8, b1, f8)", cache=True)
    def step(
        s: np.ndarray,
        c: np.ndarray,
        dt_s: float,
        powerd_W: float,
        tas_m_s: float,
        on_ground: bool,
        air_density_kg_m3: float,
    ) -> None:
        """Powertrain.step after its input checks (the module docstring)."""
        _ = sources_key  # a closure cell: numba hashes its value into the cache key
        battery_limits(s, c, dt_s)
        dis_max = s[BAT_DIS_MAX_W]
        chg_max = s[BAT_CHG_MAX_W]
        cont = s[PT_CONT_W]
        lim = s[PT_TAKEOFF_W] if s[PT_OVERLOAD_J] < s[PT_BUDGET_J] else cont
        s[PT_MOTOR_LIMIT_W] = lim
        regen = _regen_W(s, c, tas_m_s, on_ground, chg_max, air_density_kg_m3)
        ice_avail = _ice_and_powera(s, c, dt_s, dis_max, lim)
        s[PT_POWERD_W] = powerd_W
        on, gen_sp, shaft = _decide(s, c, powerd_W, ice_avail, dis_max, chg_max, lim, regen)
        eta = s[PT_ETA]
        if gen_sp > ice_avail:
            gen_sp = ice_avail
        elif not gen_sp >= 0.0:
            gen_sp = 0.0
        ice_step(s, c, on and ice_avail > 0.0, gen_sp / eta, dt_s)
        gen = s[ICE_POWER_W] * eta
        mdc = s[PT_LOAD_W] if shaft == s[PT_LOAD_SHAFT_W] else dc_from_shaft_W(shaft, c)
        b = mdc - gen
        if b > dis_max or b < -chg_max:
            shaft, gen, mdc, b = _dc_bus(s, c, dt_s, shaft, gen, mdc, dis_max, chg_max)
        battery_step(s, c, b, dt_s)
        s[PT_POWER_SHAFT_W] = shaft
        s[PT_GENERATOR_POWER_W] = gen
        s[PT_MOTOR_POWER_W] = mdc
        s[PT_BATTERY_POWER_W] = b
        if shaft > cont:
            s[PT_OVERLOAD_J] += (shaft - cont) * dt_s
        elif s[PT_OVERLOAD_J] > 0.0:
            o = s[PT_OVERLOAD_J] - (cont - shaft) * dt_s
            s[PT_OVERLOAD_J] = o if o > 0.0 else 0.0
        _book(s, dt_s, shaft, gen, mdc, b)
        s[PT_FLOW_CASE] = _flow_case(s[PT_EPS], mdc, gen, b)
        s[PT_STEPS] += 1.0
        s[PT_TIME_S] += dt_s

    return step


_T0 = time.perf_counter()
step = _build_step(int(sources_sha256()[:15], 16))
LOAD_S = time.perf_counter() - _T0
"""Seconds this import spent compiling `step` (a first run after an edit) or loading it from the
cache."""


def load() -> float:
    """`step` is compiled (or loaded) at import with its one signature: the seconds that took."""
    return LOAD_S


def compiled_versions() -> int:
    """How many compiled versions of `step` this process holds (1: its one signature)."""
    return len(step.overloads)
