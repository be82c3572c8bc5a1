"""The seed paper's experiments (section 3, Figures 12-16) on the simulated device, over what is
not known.

`run_experiment` moves the handle forth and back over the stroke while the device renders one
pattern, as the operator did in the paper, and returns the force error, the motion that produced
it (travel, bump crossings, stuck time, peak speed: was the pattern *exercised*?) and the
stability verdict. `reproduce(grid)` runs every panel of Figures 12-16 for the three hand sets
at 50 and 100 mm/s, the sweep beyond the paper's optimum, Eq. 42's bandwidth beside the
simulated loop's, both readings of the two points the paper leaves ambiguous, and the paper's
claims as `findings`, each over a grid of the unknown parameters (`UNCERTAIN`). The grid points
are independent seeded jobs (`grid_jobs`) mapped over an executor (`run_grid_point`), by
default a process pool. `write_figures` draws the PNGs.

Operators (`OPERATORS`), the hand's intended position x_i through the arm of lever/human.py:

- "position" (the default for every panel): a firm hand that moves the handle along the planned
  path, through the grip, at constant speed between reversals, as the paper's operator "moved
  the lever forth and back". The set's hand mass stays; its arm is stiffened to a critically
  damped 20 Hz position servo around the planned path (an idealisation: stiffer than a human arm
  at voluntary bandwidths, it stands in for a hand that keeps the planned speed).
- "internal": the set's own soft arm (k_h = 175-300 N/m), the intent planned with an inverse
  model of that arm (an internal model, as in human motor control): k_h x_i + b_h x_i' = m_h a_p
  + b_h v_p + k_h x_ph - f_h, with f_h = f_expected - m_md a_p and x_ph = x_p - f_h / k_grip;
  f_expected is the slowly varying part of the pattern (friction smoothed over the reversal; the
  return force; the graininess' mean). Bumps and grain ripple are felt, not planned for, so the
  handle may stop short of a bump or stick in the grain (then the panel is not exercised).
- "internal-patterns": the same, planning also for the bump and the grain at the planned
  position.

Stability criterion (`stable`): both
  (1) linear: every pole of the linearised closed loop (lever/analysis.LinearModel) has a
      negative real part, and
  (2) simulated: the force error's content above 50 Hz has an rms below 0.5 N outside +-50 ms of
      reference steps (a true step's broadband content is not instability), and the motor
      command is at its limit in less than 1 % of the ticks, not counting +-20 ms around
      end-stop contacts.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from cosim.contracts.errors import UserError
from cosim.contracts.messages import Bump, Friction, Graininess, HapticScene, ReturnForce
from lever import kernel as K
from lever.analysis import LinearModel, paper_Gf, simulated_response
from lever.control import ControlParams
from lever.device import DeviceParams, SimLever
from lever.human import HANDS, HandParams, back_and_forth_m
from lever.patterns import bump_force_N, graininess_force_N, return_force_N

# Section 3 parameter list: friction F_c = 10 N, F_s = 10.2 N, b_v = 0, delta_v = 5 mm/s,
# K_vs = 10 N/mm; bump F_b_max = 10 N, p_b = 75 mm, w_b = 4 mm; graininess 10 N, w_g = 4 mm;
# "the general force level was 10 N" (the CRF). Zones and the CRF onset are not given: the
# grain zone is 30-120 mm, the CRF acts beyond mid-stroke (75 mm), so the hand crosses its step.
SCENES: dict[str, HapticScene] = {
    "free": HapticScene(),
    "return": HapticScene(return_force=ReturnForce(force_N=10.0, onset_m=0.075)),
    "friction": HapticScene(friction=Friction()),
    "bump": HapticScene(bumps=(Bump(center_m=0.075, width_m=0.004, max_N=10.0),)),
    "graininess": HapticScene(
        graininess=Graininess(max_N=10.0, width_m=0.004, start_m=0.03, end_m=0.12)
    ),
    # Eq. 9 read with F_g_max as the peak ("F_g_max is its maximum"): 0..F_g_max, not 0..2 F_g_max
    "graininess-peak": HapticScene(
        graininess=Graininess(max_N=5.0, width_m=0.004, start_m=0.03, end_m=0.12)
    ),
}

PANELS: list[tuple[str, str, float, float]] = [
    ("12a", "return", 100.0, 1.8),
    ("12b", "return", 1000.0, 1.8),
    ("13a", "friction", 100.0, 1.8),
    ("13b", "friction", 1000.0, 1.8),
    ("14a", "bump", 1000.0, 1.8),
    ("14b", "bump", 1000.0, 0.5),
    ("15a", "graininess", 1000.0, 1.8),
    ("15b", "graininess", 1000.0, 0.5),
    ("16a", "return", 1000.0, 0.5),
    ("16b", "friction", 1000.0, 0.5),
]
"""(figure, pattern, D_rad_s, m_md_kg) of every panel of Figures 12-16."""

HUMANS = ("a", "b", "c")
SPEEDS_M_S = (0.05, 0.10)
OPERATORS = ("position", "internal", "internal-patterns")
DEFAULT_OPERATOR = "position"
FIRM_ARM_HZ = 20.0
"""Natural frequency of the position operator's stiffened arm (critically damped)."""

LOW_M, HIGH_M = 0.04, 0.11
"""Planned travel of the operator's hand (the soft arms of the internal operators overshoot it
by 10-40 mm at 100 mm/s; the margin keeps them off the end stops in most runs)."""
REVERSAL_S = 0.5
"""Duration of each reversal of the planned motion (sinusoidal velocity)."""
SKIP_S = 0.5
"""Metrics are taken after the first SKIP_S (the start from rest)."""
HF_CUTOFF_HZ = 50.0
HF_RMS_LIMIT_N = 0.5
SAT_FRACTION_LIMIT = 0.01
STEP_N = 1.0
"""A reference change above this in one tick (0.1 ms) is a step (a 2 mm ramp of 10 N at
100 mm/s changes 0.05 N a tick; the 2 F_g_max grain at 100 mm/s 0.16 N)."""
STEP_GUARD_S = 0.05
REVERSAL_WINDOW_S = 0.05
"""The velocity-reversal error is the rms within +-50 ms of each sign change of the measured
velocity."""

# "exercised": the handle covered the planned stroke, crossed every bump, did not stick
MIN_COVERAGE = 0.85
MAX_STUCK_FRACTION = 0.10
STUCK_SPEED_FRACTION = 0.2


# ---- the unknowns ------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Uncertain:
    """A parameter nobody measured: its range, the default inside it, and where both come from."""

    name: str
    low: float
    default: float
    high: float
    source: str


UNCERTAIN: dict[str, Uncertain] = {
    u.name: u
    for u in (
        Uncertain(
            "grip_stiffness_N_m",
            3.0e3,
            1.0e4,
            3.0e4,
            "grasp of a knob/handle between hand and device: identified hand-grasp stiffness "
            "rises with grip force (Hasser & Cutkosky 2002, pinch grasp of a haptic knob; "
            "Kuchenbecker et al. 2003, wrist and grasp); low end a light hold, high end a firm "
            "power grasp; the ends are this project's reading of those trends, not quoted "
            "values; default the geometric middle, fixed before any result on this grid",
        ),
        Uncertain(
            "grip_damping_N_s_m",
            15.0,
            50.0,
            150.0,
            "same sources as the grip stiffness (damping rises with grip force too); low end "
            "the earlier default (damping ratio ~0.1 on the apparent mass), default the "
            "geometric middle, fixed before any result on this grid",
        ),
        Uncertain(
            "handle_mass_kg",
            0.05,
            0.10,
            0.15,
            "mass outboard of the force sensor, not in the paper: a grip knob of 30-130 g plus "
            "half a miniature load cell (~20 g, Burster 8511 class); default the parts' sum",
        ),
        Uncertain(
            "handle_stiffness_N_m",
            2.0e5,
            5.0e5,
            2.0e6,
            "forcer/sensor/knob in series, not in the paper: a miniature strain-gauge load "
            "cell deflects ~20 um at 20 N (~1e6 N/m), knob and mount of the same order or "
            "softer in series",
        ),
        Uncertain(
            "plant_mass_ratio",
            0.8,
            1.0,
            1.2,
            "plant mass over the controller's nominal m_m = 1.8 kg, which is a CAD estimate "
            "(paper Table 1): +-20 %",
        ),
    )
}
GRIDS = ("point", "quick", "full")
"""point: the defaults only; quick: the defaults and each unknown alone at both ends of its
range (11 points); full: every combination of low / default / high (3^5 = 243 points)."""


def grid_points(grid: str, base: dict[str, float] | None = None) -> list[dict[str, float]]:
    """The grid's points (the first is the default point, `base` overriding the defaults)."""
    if grid not in GRIDS:
        raise UserError(f"unknown grid {grid!r}: must be one of {', '.join(GRIDS)}")
    default = {n: u.default for n, u in UNCERTAIN.items()}
    default.update(base or {})
    points = [default]
    if grid == "quick":
        for n, u in UNCERTAIN.items():
            for v in (u.low, u.high):
                if v != default[n]:
                    points.append({**default, n: v})
    elif grid == "full":
        levels = [sorted({u.low, default[n], u.high}) for n, u in UNCERTAIN.items()]
        for combo in itertools.product(*levels):
            pt = dict(zip(UNCERTAIN, combo, strict=True))
            if pt != default:
                points.append(pt)
    return points


def parse_overrides(items: Iterable[str]) -> dict[str, float]:
    """`NAME=VALUE` settings of the unknowns, checked against their declared ranges."""
    out: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep:
            raise UserError(f"--set {item!r}: expected NAME=VALUE")
        if name not in UNCERTAIN:
            raise UserError(
                f"--set {item!r}: unknown parameter {name!r}: one of {', '.join(UNCERTAIN)}"
            )
        try:
            v = float(text)
        except ValueError:
            raise UserError(f"--set {item!r}: {text!r} is not a number") from None
        u = UNCERTAIN[name]
        if not (u.low <= v <= u.high):
            raise UserError(
                f"--set {item!r}: {name} = {v:g} is outside its declared range [{u.low:g}, {u.high:g}]"
            )
        out[name] = v
    return out


def point_device(point: dict[str, float], base: DeviceParams | None = None) -> DeviceParams:
    """The device of a grid point (the controller's nominal mass stays 1.8 kg)."""
    base = base or DeviceParams()
    return replace(
        base,
        handle_mass_kg=point["handle_mass_kg"],
        handle_stiffness_N_m=point["handle_stiffness_N_m"],
        mass_kg=ControlParams().mass_kg * point["plant_mass_ratio"],
    )


def point_hand(point: dict[str, float], human: str) -> HandParams:
    """Hand set `human` holding the handle through the grid point's grip."""
    return replace(
        HANDS[human],
        coupling="grip",
        grip_stiffness_N_m=point["grip_stiffness_N_m"],
        grip_damping_N_s_m=point["grip_damping_N_s_m"],
    )


# ---- one run -------------------------------------------------------------------------------------
def expected_force_N(
    scene: HapticScene, x_m: float, v_m_s: float, speed_m_s: float, patterns: bool = False
) -> float:
    """The pattern force the operator expects at his planned position/velocity.

    Friction smoothed over the reversal, the return force, and the graininess' mean (-F_g_max in
    its zone); with `patterns` also the bumps and the grain itself at the planned position.
    """
    f = 0.0
    if scene.friction is not None:
        s = max(-1.0, min(1.0, 2.0 * v_m_s / speed_m_s))
        f -= scene.friction.coulomb_N * s
    g = scene.graininess
    if g is not None:
        if patterns:
            f += graininess_force_N(x_m, g.max_N, g.width_m, g.start_m, g.end_m)
        else:  # the grain mean, -F_g_max, ramped in over two grains at the zone edges
            ramp = 2.0 * g.width_m
            w = min(1.0, max(0.0, (x_m - g.start_m) / ramp), max(0.0, (g.end_m - x_m) / ramp))
            f -= g.max_N * w
    if patterns:
        for b in scene.bumps:
            f += bump_force_N(x_m, b.center_m, b.width_m, b.max_N)
    r = scene.return_force
    if r is not None:
        f += return_force_N(x_m, r.force_N, r.onset_m, 0.01)
    return f


def _firm(hand: HandParams) -> HandParams:
    """The position operator's hand: the set's mass on a critically damped FIRM_ARM_HZ servo."""
    w = 2.0 * math.pi * FIRM_ARM_HZ
    k = hand.mass_kg * w * w
    return replace(hand, stiffness_N_m=k, damping_N_s_m=2.0 * math.sqrt(k * hand.mass_kg))


def run_experiment(
    pattern: str,
    D_rad_s: float,
    m_md_kg: float,
    hand: HandParams,
    speed_m_s: float,
    duration_s: float,
    device: DeviceParams | None = None,
    seed: int = 0,
    keep_trace: bool = False,
    operator: str = "internal",
) -> dict[str, Any]:
    """One forth-and-back run with one pattern; metrics over the run after the first 0.5 s."""
    if operator not in OPERATORS:
        raise UserError(f"unknown operator {operator!r}: must be one of {', '.join(OPERATORS)}")
    device = device or DeviceParams()
    control = ControlParams(D_rad_s=D_rad_s, desired_mass_kg=m_md_kg)
    scene = SCENES[pattern]
    run_hand = _firm(hand) if operator == "position" else hand
    lev = SimLever(device, control, run_hand, seed=seed, position0_m=LOW_M)
    chunk = 100
    T = device.control_period_s
    n_chunks = round(duration_s / (chunk * T))
    tr = np.zeros((n_chunks * chunk, K.TRACE_COLS))
    v_plan = np.zeros(n_chunks)
    mh, bh, kh = hand.mass_kg, hand.damping_N_s_m, max(hand.stiffness_N_m, 1e-9)
    k_grip = hand.grip_stiffness_N_m if hand.coupling == "grip" else math.inf
    plans = operator == "internal-patterns"
    dt = chunk * T
    x_i = LOW_M
    v_prev = 0.0
    for c in range(n_chunks):
        t_end = (c + 1) * dt
        x_p, v_p = back_and_forth_m(t_end, LOW_M, HIGH_M, speed_m_s, REVERSAL_S)
        v_plan[c] = v_p
        if operator == "position":
            x_i = x_p
        else:
            a_p = (v_p - v_prev) / dt
            # the force the hand expects from the device: the pattern minus the apparent inertia
            f_h = expected_force_N(scene, x_p, v_p, speed_m_s, plans) - m_md_kg * a_p
            x_ph = x_p - f_h / k_grip  # where the hand must be for the handle to be at x_p
            # arm inverse model: k_h x_i + b_h x_i' = m_h a + b_h v + k_h x_ph - f_h
            target = x_ph + (mh * a_p + bh * v_p - f_h) / kh
            x_i = target + (x_i - target) * math.exp(-kh * dt / bh) if bh > 0 else target
        v_prev = v_p
        lev.set_scene(scene)
        lev.advance(chunk, x_i, tr[c * chunk : (c + 1) * chunk])
    skip = round(SKIP_S / T)
    err = tr[skip:, K.TR_FREF] - tr[skip:, K.TR_FMEAS]
    rms = float(np.sqrt(np.mean(err**2)))
    peak = float(np.max(np.abs(err)))
    guard = round(STEP_GUARD_S / T)
    steps = np.abs(np.diff(tr[:, K.TR_FREF], prepend=tr[0, K.TR_FREF]))[skip:] > STEP_N
    near_step = _dilate(steps, guard)
    hf_all = _highpass(err, T, HF_CUTOFF_HZ)
    hf = float(np.sqrt(np.mean(hf_all[~near_step] ** 2))) if (~near_step).any() else 0.0
    hf_with_steps = float(np.sqrt(np.mean(hf_all**2)))
    x1 = tr[skip:, K.TR_X1]
    at_stop = (x1 < 0.0) | (x1 > device.stroke_m)
    near_stop = _dilate(at_stop, round(0.02 / T))
    saturated = np.abs(tr[skip:, K.TR_FCMD]) >= device.force_peak_N * 0.999
    sat = float(np.mean(saturated & ~near_stop))
    motion = motion_metrics(tr[skip:], np.repeat(v_plan, chunk)[skip:], scene, speed_m_s)
    out: dict[str, Any] = {
        "operator": operator,
        "rms_error_N": round(rms, 4),
        "peak_error_N": round(peak, 3),
        "reversal_rms_error_N": round(reversal_rms_error_N(tr[skip:], T), 4),
        "hf_error_rms_N": round(hf, 4),
        "hf_error_rms_with_steps_N": round(hf_with_steps, 4),
        "saturated_fraction": round(sat, 4),
        "end_stop_fraction": round(float(np.mean(at_stop)), 4),
        "sim_stable": bool(hf < HF_RMS_LIMIT_N and sat < SAT_FRACTION_LIMIT),
        "sim_stable_with_steps": bool(hf_with_steps < HF_RMS_LIMIT_N and sat < SAT_FRACTION_LIMIT),
        **motion,
    }
    if keep_trace:
        out["trace"] = tr
    return out


def _dilate(mask: np.ndarray, half: int) -> np.ndarray:
    """True within `half` samples of any True of `mask`."""
    if not mask.any():
        return mask
    return np.convolve(mask.astype(float), np.ones(2 * half + 1), mode="same") > 0.5


def motion_metrics(
    tr: np.ndarray, v_plan: np.ndarray, scene: HapticScene, speed_m_s: float
) -> dict[str, Any]:
    """What the handle did: travel, bump-centre crossings, stuck share of the stroke, peak speed,
    and whether that exercised the pattern (see MIN_COVERAGE, MAX_STUCK_FRACTION)."""
    x = tr[:, K.TR_X]
    v = tr[:, K.TR_V]
    lo, hi = float(np.min(x)), float(np.max(x))
    coverage = max(0.0, min(hi, HIGH_M) - max(lo, LOW_M)) / (HIGH_M - LOW_M)
    crossings = []
    for b in scene.bumps:
        # a crossing goes from one flank's peak (c -+ w) to the other's: rocking on the top is not
        side = np.where(x < b.center_m - b.width_m, -1, np.where(x > b.center_m + b.width_m, 1, 0))
        s = side[side != 0]
        crossings.append(int(np.count_nonzero(np.diff(s) != 0)) if len(s) else 0)
    cruise = np.abs(v_plan) >= 0.99 * speed_m_s
    stuck = (
        float(np.mean(np.abs(v[cruise]) < STUCK_SPEED_FRACTION * speed_m_s))
        if cruise.any()
        else 1.0
    )
    # snapping back against the plan (stick-slip over the grain) passes through the stuck band
    # too quickly to count as stuck: its share of the cruise is reported beside it
    backward = float(np.mean(v[cruise] * v_plan[cruise] < 0.0)) if cruise.any() else 0.0
    in_zone = [LOW_M <= b.center_m <= HIGH_M for b in scene.bumps]
    crossed = all(c >= 1 for c, z in zip(crossings, in_zone, strict=True) if z)
    return {
        "travel_m": round(hi - lo, 5),
        "coverage": round(coverage, 3),
        "crossings": crossings,
        "stuck_fraction": round(stuck, 4),
        "backward_fraction": round(backward, 4),
        "peak_speed_m_s": round(float(np.max(np.abs(v))), 4),
        "exercised": bool(coverage >= MIN_COVERAGE and crossed and stuck < MAX_STUCK_FRACTION),
    }


def reversal_rms_error_N(tr: np.ndarray, T: float) -> float:
    """Rms force error within +-REVERSAL_WINDOW_S of each sign change of the measured velocity."""
    v = tr[:, K.TR_V]
    e = tr[:, K.TR_FREF] - tr[:, K.TR_FMEAS]
    flips = np.zeros(len(v), dtype=bool)
    flips[1:] = np.diff(np.sign(v)) != 0
    mask = _dilate(flips, round(REVERSAL_WINDOW_S / T))
    if not mask.any():
        return float("nan")
    return float(np.sqrt(np.mean(e[mask] ** 2)))


def _highpass(x: np.ndarray, T: float, cutoff_Hz: float) -> np.ndarray:
    """The part of x above cutoff_Hz (FFT brick-wall, on the mean-removed signal)."""
    x = x - np.mean(x)
    X = np.fft.rfft(x)
    f = np.fft.rfftfreq(len(x), T)
    X[f < cutoff_Hz] = 0.0
    return np.fft.irfft(X, len(x))


def _highpass_rms(x: np.ndarray, T: float, cutoff_Hz: float) -> float:
    return float(np.sqrt(np.mean(_highpass(x, T, cutoff_Hz) ** 2)))


def linear_stable(device: DeviceParams, D_rad_s: float, m_md_kg: float, hand: HandParams) -> bool:
    lm = LinearModel(device, ControlParams(D_rad_s=D_rad_s, desired_mass_kg=m_md_kg), hand)
    return lm.max_real_pole() < 0.0


# ---- one grid point ------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class GridJob:
    """One independent, seeded grid point: what an executor maps `run_grid_point` over."""

    index: int
    point: dict[str, float]
    seed: int
    quick: bool = False
    detail: bool = False
    """The default point: also the other operators, the readings and the transfer function."""


SWEEP_D = (1000.0, 1500.0, 2000.0, 3000.0)
SWEEP_MMD = (0.5, 0.4, 0.3, 0.2, 0.1)


def _durations(quick: bool) -> tuple[float, float]:
    """(panel run, sweep run) durations in seconds: the panel run holds two full cycles at
    50 mm/s (a cycle is 2 x (70 mm / 50 mm/s + reversal))."""
    return (3.5, 2.0) if quick else (6.5, 3.0)


def run_panels(
    point: dict[str, float],
    quick: bool,
    seed: int,
    operator: str = DEFAULT_OPERATOR,
    figures: Iterable[str] | None = None,
) -> list[dict[str, Any]]:
    dur, _ = _durations(quick)
    dev = point_device(point)
    wanted = set(figures) if figures is not None else None
    out = []
    for fig, pattern, D, mmd in PANELS:
        if wanted is not None and fig not in wanted:
            continue
        for human in HUMANS:
            hand = point_hand(point, human)
            for speed in SPEEDS_M_S:
                r = run_experiment(pattern, D, mmd, hand, speed, dur, dev, seed, operator=operator)
                r.pop("sim_stable_with_steps")
                out.append(
                    {
                        "figure": fig,
                        "pattern": pattern,
                        "D_rad_s": D,
                        "m_md_kg": mmd,
                        "speed_m_s": speed,
                        "human": human,
                        **r,
                        "stable": r["sim_stable"] and linear_stable(dev, D, mmd, hand),
                    }
                )
    return out


def run_sweep(point: dict[str, float], quick: bool, seed: int) -> list[dict[str, Any]]:
    """Friction at 50 mm/s beyond the optimum (D >= 1000, m_md <= 0.5), every hand set."""
    _, dur = _durations(quick)
    dev = point_device(point)
    out = []
    for human in HUMANS:
        hand = point_hand(point, human)
        for D in SWEEP_D:
            for mmd in SWEEP_MMD:
                lin = linear_stable(dev, D, mmd, hand)
                r = run_experiment(
                    "friction", D, mmd, hand, 0.05, dur, dev, seed, operator=DEFAULT_OPERATOR
                )
                out.append(
                    {
                        "D_rad_s": D,
                        "m_md_kg": mmd,
                        "human": human,
                        "operator": DEFAULT_OPERATOR,
                        "stable": bool(lin and r["sim_stable"]),
                        "linear_stable": lin,
                        "sim_stable": r["sim_stable"],
                        "rms_error_N": r["rms_error_N"],
                        "hf_error_rms_N": r["hf_error_rms_N"],
                        **{k: r[k] for k in ("travel_m", "crossings", "stuck_fraction")},
                        **{k: r[k] for k in ("peak_speed_m_s", "exercised")},
                    }
                )
    return out


def stability_boundary(sweep: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per hand set and D: the lowest m_md that is stable, by both criteria and by each alone,
    going down from 0.5 kg (None: already 0.5 kg is not)."""
    out = []
    for human in HUMANS:
        for D in SWEEP_D:
            rows = sorted(
                (r for r in sweep if r["human"] == human and r["D_rad_s"] == D),
                key=lambda r: -r["m_md_kg"],
            )
            row: dict[str, Any] = {"human": human, "D_rad_s": D}
            for key, name in (
                ("stable", "min_stable_m_md_kg"),
                ("linear_stable", "min_linear_stable_m_md_kg"),
                ("sim_stable", "min_sim_stable_m_md_kg"),
            ):
                lowest = None
                for r in rows:
                    if not r[key]:
                        break
                    lowest = r["m_md_kg"]
                row[name] = lowest
            out.append(row)
    return out


def _panel(panels: list[dict[str, Any]], fig: str, human: str, speed: float) -> dict[str, Any]:
    return next(
        p for p in panels if p["figure"] == fig and p["human"] == human and p["speed_m_s"] == speed
    )


def claims(
    panels: list[dict[str, Any]], sweep: list[dict[str, Any]], bandwidth: dict[str, Any]
) -> dict[str, dict[str, Any]]:
    """Every claim of the paper's section 3 and discussion at one grid point: holds, exercised."""

    def every(pred: Callable[[str, float], bool], speeds: Iterable[float] = SPEEDS_M_S) -> bool:
        return all(pred(h, v) for h in HUMANS for v in speeds)

    def ex(figs: Iterable[str], speeds: Iterable[float] = SPEEDS_M_S) -> bool:
        return all(
            _panel(panels, f, h, v)["exercised"] for f in figs for h in HUMANS for v in speeds
        )

    def rev(fig: str, h: str, v: float) -> float:
        return _panel(panels, fig, h, v)["reversal_rms_error_N"]

    def rms(fig: str, h: str, v: float) -> float:
        return _panel(panels, fig, h, v)["rms_error_N"]

    def stable(fig: str, h: str, v: float) -> bool:
        return _panel(panels, fig, h, v)["stable"]

    out: dict[str, dict[str, Any]] = {}
    out["fig12_high_D_lowers_reversal_error"] = {
        "holds": every(lambda h, v: rev("12b", h, v) <= 0.8 * rev("12a", h, v)),
        "exercised": ex(("12a", "12b")),
    }
    out["fig13_high_D_lowers_reversal_error"] = {
        "holds": every(lambda h, v: rev("13b", h, v) <= 0.8 * rev("13a", h, v)),
        "exercised": ex(("13a", "13b")),
    }
    e14 = ex(("14a", "14b"))
    out["fig14_low_m_md_renders_bump_better"] = {
        "holds": e14 and every(lambda h, v: rms("14b", h, v) < rms("14a", h, v)),
        "exercised": e14,
    }
    e15 = ex(("15a", "15b"))
    out["fig15_low_m_md_renders_grain_better"] = {
        "holds": e15 and every(lambda h, v: rms("15b", h, v) <= 0.7 * rms("15a", h, v)),
        "exercised": e15,
    }
    out["fig16_optimum_accurate_and_stable"] = {
        "holds": every(
            lambda h, v: (
                rms("16a", h, v) < 0.5
                and rms("16b", h, v) < 0.5
                and stable("16a", h, v)
                and stable("16b", h, v)
            ),
            speeds=(0.05,),
        ),
        "exercised": ex(("16a", "16b"), speeds=(0.05,)),
    }
    beyond = [r for r in sweep if r["D_rad_s"] > 1000.0 or r["m_md_kg"] < 0.5]
    opt = [r for r in sweep if r["D_rad_s"] == 1000.0 and r["m_md_kg"] == 0.5]
    out["beyond_optimum_oscillates"] = {
        "holds": all(r["stable"] for r in opt)
        and all(any(not r["stable"] for r in beyond if r["human"] == h) for h in HUMANS),
        "exercised": all(r["exercised"] for r in sweep if r["stable"]),
    }
    out["all_panels_stable"] = {
        "holds": all(p["stable"] for p in panels),
        "exercised": all(p["exercised"] for p in panels),
    }
    lo, hi = bandwidth.get("grip_D100_Hz"), bandwidth.get("grip_D1000_Hz")
    out["high_D_raises_bandwidth"] = {
        "holds": bool(lo is not None and hi is not None and hi > 2.0 * lo),
        "exercised": True,
    }
    return out


CLAIMS: dict[str, str] = {
    "fig12_high_D_lowers_reversal_error": "Fig. 12: with the CRF at m_md = 1.8 kg, D = 1000 "
    "lowers the force error at the velocity reversals against D = 100 (<= 0.8x, every hand "
    "set, 50 and 100 mm/s)",
    "fig13_high_D_lowers_reversal_error": "Fig. 13: the same with friction",
    "fig14_low_m_md_renders_bump_better": "Fig. 14: m_md = 0.5 kg renders the bump better than "
    "1.8 kg (14b < 14a, every hand set and speed, panels exercised)",
    "fig15_low_m_md_renders_grain_better": "Fig. 15: m_md = 0.5 kg renders the grain better "
    "(15b <= 0.7x 15a, every hand set and speed, panels exercised)",
    "fig16_optimum_accurate_and_stable": "Fig. 16: at the optimum D = 1000, m_md = 0.5 kg, CRF "
    "and friction render accurately (< 0.5 N rms at 50 mm/s) and stably for every hand set",
    "beyond_optimum_oscillates": "Section 3: beyond the optimum (higher D, lower m_md) the loop "
    "gradually oscillates, while the optimum itself is stable (every hand set)",
    "all_panels_stable": "Figs. 12-16: every panel's setting is stable for every hand set",
    "high_D_raises_bandwidth": "Eq. 42 / discussion: D = 1000 raises the force bandwidth over "
    "D = 100 (Eq. 42: 7.9 -> 79 Hz); here: the linearised device with the grip, -3 dB above 2x",
}


def run_grid_point(job: GridJob) -> dict[str, Any]:
    """Everything measured at one grid point (the executor function: picklable in, JSON out)."""
    point = job.point
    panels = run_panels(point, job.quick, job.seed)
    sweep = run_sweep(point, job.quick, job.seed)
    bw = linear_bandwidth(point)
    out: dict[str, Any] = {
        "index": job.index,
        "point": point,
        "claims": claims(panels, sweep, bw),
        "boundary": stability_boundary(sweep),
        "linear_bandwidth_Hz": bw,
    }
    if job.detail:
        out["panels"] = panels
        out["sweep"] = sweep
        out["operators"] = [
            p
            for op in OPERATORS
            if op != DEFAULT_OPERATOR
            for p in run_panels(point, job.quick, job.seed, op, ("14a", "14b", "15a", "15b"))
        ]
        out["readings"] = readings(point, job.quick, job.seed)
        out["transfer_function"] = transfer_function(point_device(point), job.quick, point)
    return out


def readings(point: dict[str, float], quick: bool, seed: int) -> list[dict[str, Any]]:
    """Both readings where the paper is ambiguous, at 50 mm/s, default operator, every hand set:
    Eq. 9 with F_g_max as amplitude (0..2 F_g_max) or as peak, and the return force's onset as
    today's 2 mm ramp or as a true step (judged with and without the step guard)."""
    dur, _ = _durations(quick)
    dev = point_device(point)
    step_dev = replace(dev, return_onset_width_m=0.0)
    cases = [
        ("eq9_amplitude", "15a", "graininess", 1000.0, 1.8, dev),
        ("eq9_amplitude", "15b", "graininess", 1000.0, 0.5, dev),
        ("eq9_peak", "15a", "graininess-peak", 1000.0, 1.8, dev),
        ("eq9_peak", "15b", "graininess-peak", 1000.0, 0.5, dev),
        ("return_ramp_2mm", "16a", "return", 1000.0, 0.5, dev),
        ("return_step", "16a", "return", 1000.0, 0.5, step_dev),
        ("return_ramp_2mm", "12b", "return", 1000.0, 1.8, dev),
        ("return_step", "12b", "return", 1000.0, 1.8, step_dev),
    ]
    out = []
    for reading, fig, pattern, D, mmd, d in cases:
        for human in HUMANS:
            hand = point_hand(point, human)
            r = run_experiment(pattern, D, mmd, hand, 0.05, dur, d, seed, operator=DEFAULT_OPERATOR)
            lin = linear_stable(d, D, mmd, hand)
            out.append(
                {
                    "reading": reading,
                    "figure": fig,
                    "human": human,
                    "rms_error_N": r["rms_error_N"],
                    "peak_error_N": r["peak_error_N"],
                    "hf_error_rms_N": r["hf_error_rms_N"],
                    "hf_error_rms_with_steps_N": r["hf_error_rms_with_steps_N"],
                    "stable": bool(lin and r["sim_stable"]),
                    "stable_without_step_guard": bool(lin and r["sim_stable_with_steps"]),
                    "exercised": r["exercised"],
                }
            )
    return out


# ---- bandwidth -----------------------------------------------------------------------------------
TF_HAND = "a"
TF_MMD = 1.8
TF_D = (100.0, 1000.0)


def tf_device(device: DeviceParams) -> DeviceParams:
    """The device in its linear regime: no Coulomb friction/stiction (the only hard nonlinearity
    a small sine meets), everything else as built."""
    return replace(device, coulomb_N=0.0, stiction_N=0.0)


def bandwidth_of(freqs_Hz: np.ndarray, mag: np.ndarray) -> dict[str, float | None]:
    """-3 dB frequency (first fall of |G| below 1 / sqrt 2, log-interpolated; the force loop's
    DC gain is 1; None if it never falls) and the resonance peak (max |G| and where)."""
    ref = 1.0 / math.sqrt(2.0)
    below = np.nonzero(mag < ref)[0]
    f3 = None
    if len(below):
        i = int(below[0])
        if i == 0:
            f3 = float(freqs_Hz[0])
        else:
            l0, l1 = math.log(freqs_Hz[i - 1]), math.log(freqs_Hz[i])
            w = (mag[i - 1] - ref) / (mag[i - 1] - mag[i])
            f3 = float(math.exp(l0 + w * (l1 - l0)))
    j = int(np.argmax(mag))
    return {
        "minus3dB_Hz": None if f3 is None else round(f3, 3),
        "peak_mag": round(float(mag[j]), 4),
        "peak_Hz": round(float(freqs_Hz[j]), 3),
    }


def _tf_cases(point: dict[str, float] | None) -> list[tuple[str, float, HandParams]]:
    pt = point or {n: u.default for n, u in UNCERTAIN.items()}
    grip = point_hand(pt, TF_HAND)
    return [
        (coupling, D, grip if coupling == "grip" else grip.with_coupling("rigid"))
        for coupling in ("rigid", "grip")
        for D in TF_D
    ]


def linear_bandwidth(point: dict[str, float]) -> dict[str, float | None]:
    """-3 dB of the linearised device at D = 100 and 1000 (hand a, m_md = 1.8, grip and rigid;
    None when that loop is unstable or never falls 3 dB)."""
    dev = tf_device(point_device(point))
    f = np.geomspace(0.5, 1000.0, 300)
    out: dict[str, float | None] = {}
    for coupling, D, hand in _tf_cases(point):
        lm = LinearModel(dev, ControlParams(D_rad_s=D, desired_mass_kg=TF_MMD), hand)
        key = f"{coupling}_D{D:g}_Hz"
        if lm.max_real_pole() >= 0.0:
            out[key] = None
            continue
        out[key] = bandwidth_of(f, np.abs(lm.response(f, "hand")))["minus3dB_Hz"]
    return out


def transfer_function(
    device: DeviceParams, quick: bool = False, point: dict[str, float] | None = None
) -> dict[str, Any]:
    """|G_f| and phase: Eq. 42 (paper), the linearised device and the simulated kernel, for
    D = 100 and 1000 rad/s (m_md = 1.8 kg, hand a), rigid hand and grip, with the bandwidth
    (-3 dB, resonance peak) of each. An unstable loop gets no simulated response."""
    dev = tf_device(device)
    freqs = (
        np.geomspace(1.0, 300.0, 9)
        if quick
        else np.array(
            [
                0.5,
                1.0,
                2.0,
                4.0,
                6.0,
                8.0,
                11.0,
                15.0,
                20.0,
                30.0,
                45.0,
                60.0,
                80.0,
                100.0,
                120.0,
                150.0,
                200.0,
                300.0,
            ]
        )
    )
    fine = np.geomspace(0.1, 1000.0, 300)
    out: dict[str, Any] = {
        "human": TF_HAND,
        "m_md_kg": TF_MMD,
        "freq_Hz": [round(float(f), 4) for f in fine],
        "sim_freq_Hz": [float(f) for f in freqs],
        "loops": [],
        "bandwidth_Hz": {},
    }

    def mag_phase(z: np.ndarray) -> tuple[list[float], list[float]]:
        return (
            [round(float(v), 5) for v in np.abs(z)],
            [round(float(v), 3) for v in np.degrees(np.unwrap(np.angle(z)))],
        )

    for coupling, D, hand in _tf_cases(point):
        control = ControlParams(D_rad_s=D, desired_mass_kg=TF_MMD)
        lm = LinearModel(dev, control, hand)
        pole = lm.max_real_pole()
        paper = paper_Gf(2j * np.pi * fine, control, hand.with_coupling("rigid"))
        lin = lm.response(fine, "hand")
        loop: dict[str, Any] = {
            "coupling": coupling,
            "D_rad_s": D,
            "linear_max_real_pole_1_s": round(pole, 3),
            "linear_oscillation_Hz": round(lm.oscillation_Hz(), 2),
        }
        loop["paper_mag"], loop["paper_phase_deg"] = mag_phase(paper)
        loop["linear_mag"], loop["linear_phase_deg"] = mag_phase(lin)
        bw = {
            "paper": bandwidth_of(fine, np.abs(paper)),
            "linear": bandwidth_of(fine, np.abs(lin)) if pole < 0 else None,
            "sim": None,
        }
        if pole < 0:
            sim = simulated_response(freqs, dev, control, hand)["hand"]
            loop["sim_mag"], loop["sim_phase_deg"] = mag_phase(sim)
            bw["sim"] = bandwidth_of(freqs, np.abs(sim))
        else:
            loop["sim_mag"] = loop["sim_phase_deg"] = None
        out["loops"].append(loop)
        out["bandwidth_Hz"][f"{coupling}_D{D:g}"] = bw
    return out


# ---- the whole study -----------------------------------------------------------------------------
def grid_jobs(
    grid: str, quick: bool = False, base: dict[str, float] | None = None, seed: int = 0
) -> list[GridJob]:
    """The grid as independent seeded jobs; the first (the default point) carries the detail."""
    return [
        GridJob(index=i, point=pt, seed=seed + i, quick=quick, detail=(i == 0))
        for i, pt in enumerate(grid_points(grid, base))
    ]


def default_executor(max_workers: int | None = None) -> Executor:
    """Process-level parallelism: one worker per core (the numba kernel is cached on disk)."""
    return ProcessPoolExecutor(max_workers=max_workers or os.cpu_count() or 1)


def map_jobs(jobs: list[GridJob], executor: Executor | None = None) -> Iterator[dict[str, Any]]:
    """`run_grid_point` over the jobs, the detailed default point first so it starts first."""
    if executor is None:
        with default_executor() as ex:
            yield from ex.map(run_grid_point, jobs)
    else:
        yield from executor.map(run_grid_point, jobs)


def reproduce(
    quick: bool = False,
    grid: str = "quick",
    base: dict[str, float] | None = None,
    executor: Executor | None = None,
    serial: bool = False,
) -> dict[str, Any]:
    """Every figure of section 3, the studies beyond it and the findings over the grid."""
    jobs = grid_jobs(grid, quick, base)
    results = [run_grid_point(j) for j in jobs] if serial else list(map_jobs(jobs, executor))
    results.sort(key=lambda r: r["index"])
    default = results[0]
    findings = []
    for cid, text in CLAIMS.items():
        at = default["claims"][cid]
        n = sum(1 for r in results if r["claims"][cid]["holds"])
        findings.append(
            {
                "id": cid,
                "claim": text,
                "holds_at_default": at["holds"],
                "exercised_at_default": at["exercised"],
                "grid_fraction": round(n / len(results), 3),
                "grid_points": len(results),
                "grid_exercised_fraction": round(
                    sum(1 for r in results if r["claims"][cid]["exercised"]) / len(results), 3
                ),
            }
        )
    device = point_device(default["point"])
    tf = default["transfer_function"]
    return {
        "grid": grid,
        "uncertain": [
            {"name": u.name, "low": u.low, "default": u.default, "high": u.high, "source": u.source}
            for u in UNCERTAIN.values()
        ],
        "default_point": default["point"],
        "device": {
            "handle_mass_kg": device.handle_mass_kg,
            "handle_stiffness_N_m": device.handle_stiffness_N_m,
            "plant_mass_kg": device.mass_kg,
            "nominal_mass_kg": ControlParams().mass_kg,
            "hand_coupling_default": "grip",
        },
        "operator_default": DEFAULT_OPERATOR,
        "panels": default["panels"],
        "operators": default["operators"],
        "sweep": default["sweep"],
        "stability_boundary": [{"point": r["point"], "boundary": r["boundary"]} for r in results],
        "readings": default["readings"],
        "handle_sensitivity": handle_sensitivity(device, quick),
        "transfer_function": tf,
        "findings": findings,
        "grid_results": [
            {
                "point": r["point"],
                "claims": {k: v["holds"] for k, v in r["claims"].items()},
                "linear_bandwidth_Hz": r["linear_bandwidth_Hz"],
            }
            for r in results
        ],
    }


def handle_sensitivity(device: DeviceParams, quick: bool = False) -> list[dict[str, Any]]:
    """Lowest linearly stable m_md at D = 1000 rad/s vs the two unknown handle figures (hand a,
    the default grip)."""
    out = []
    mmds = [1.8, 1.2, 1.0, 0.8, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.05]
    hand = point_hand({n: u.default for n, u in UNCERTAIN.items()}, "a")
    masses = [0.05, 0.10, 0.15]
    stiffs = [2e5, 5e5, 2e6] if quick else [1e5, 2e5, 5e5, 1e6, 2e6, 1e7]
    for m2 in masses:
        for ks in stiffs:
            dev = replace(device, handle_mass_kg=m2, handle_stiffness_N_m=ks)
            lowest = None
            for mmd in mmds:
                if linear_stable(dev, 1000.0, mmd, hand):
                    lowest = mmd
                else:
                    break
            out.append(
                {"handle_mass_kg": m2, "handle_stiffness_N_m": ks, "min_stable_m_md_kg": lowest}
            )
    return out


# ---- figures ---------------------------------------------------------------------------------
def write_figures(out_dir: str, quick: bool = False, result: dict | None = None) -> list[str]:
    """Figures 12-16 (hand a, 50 mm/s, default point and operator) as PNGs, plus the bandwidth
    plot (Eq. 42, linearised device and simulated kernel, D = 100 and 1000, rigid and grip)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out_dir, exist_ok=True)
    point = (result or {}).get("default_point") or grid_points("point")[0]
    device = point_device(point)
    hand = point_hand(point, "a")
    duration = _durations(quick)[0]
    paths = []
    for fig_no in ("12", "13", "14", "15", "16"):
        panels = [p for p in PANELS if p[0].startswith(fig_no)]
        fig, axes = plt.subplots(3, 2, figsize=(12, 7), sharex=True)
        for col, (name, pattern, D, mmd) in enumerate(panels):
            r = run_experiment(
                pattern,
                D,
                mmd,
                hand,
                0.05,
                duration,
                device,
                keep_trace=True,
                operator=DEFAULT_OPERATOR,
            )
            tr = r["trace"][::10]
            t = tr[:, K.TR_T]
            ax = axes[0, col]
            ax.plot(t, tr[:, K.TR_V] * 1000.0, color="tab:blue", lw=0.8)
            ax.set_ylabel("velocity (mm/s)")
            ax.set_title(f"Fig. {name}: {pattern}, D = {D:g} rad/s, m_md = {mmd:g} kg")
            ax = axes[1, col]
            ax.plot(t, tr[:, K.TR_FREF], color="tab:green", lw=0.8, label="reference")
            ax.plot(t, tr[:, K.TR_FMEAS], color="tab:pink", lw=0.6, label="measured")
            ax.set_ylabel("force (N)")
            ax.legend(loc="upper right", fontsize=7)
            ax = axes[2, col]
            if fig_no == "16":
                ax.plot(t, tr[:, K.TR_FCMD], color="tab:red", lw=0.6)
                ax.set_ylabel("motor force (N)")
            else:
                ax.plot(t, tr[:, K.TR_FREF] - tr[:, K.TR_FMEAS], color="tab:pink", lw=0.6)
                ax.set_ylabel("force error (N)")
            ax.set_xlabel("time (s)")
            ax.text(
                0.01,
                0.95,
                f"rms error {r['rms_error_N']:.3f} N, peak {r['peak_error_N']:.2f} N, "
                f"exercised {r['exercised']}",
                transform=ax.transAxes,
                fontsize=7,
                va="top",
            )
        fig.suptitle(
            f"Simulated device, hand (a), grip {point['grip_stiffness_N_m']:g} N/m / "
            f"{point['grip_damping_N_s_m']:g} N s/m, {DEFAULT_OPERATOR} operator, 50 mm/s "
            f"(seed paper Fig. {fig_no})"
        )
        fig.tight_layout()
        path = os.path.join(out_dir, f"fig{fig_no}.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    tf = (result or {}).get("transfer_function") or transfer_function(device, quick, point)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 8), sharex=True)
    colors = {100.0: "tab:blue", 1000.0: "tab:red"}
    for loop in tf["loops"]:
        c = colors[loop["D_rad_s"]]
        ls = "-" if loop["coupling"] == "grip" else ":"
        lab = f"D = {loop['D_rad_s']:g}, {loop['coupling']}"
        if loop["coupling"] == "rigid":
            a1.loglog(
                tf["freq_Hz"],
                loop["paper_mag"],
                color=c,
                ls="--",
                lw=1.0,
                label=f"Eq. 42, D = {loop['D_rad_s']:g}",
            )
            a2.semilogx(tf["freq_Hz"], loop["paper_phase_deg"], color=c, ls="--", lw=1.0)
        if loop["linear_max_real_pole_1_s"] < 0:
            a1.loglog(
                tf["freq_Hz"],
                loop["linear_mag"],
                color=c,
                ls=ls,
                lw=0.8,
                label=f"linearised device, {lab}",
            )
            a2.semilogx(tf["freq_Hz"], loop["linear_phase_deg"], color=c, ls=ls, lw=0.8)
        if loop["sim_mag"] is not None:
            mk = "o" if loop["coupling"] == "grip" else "s"
            a1.loglog(
                tf["sim_freq_Hz"],
                loop["sim_mag"],
                mk,
                color=c,
                ms=4,
                label=f"simulated kernel, {lab}",
            )
            a2.semilogx(tf["sim_freq_Hz"], loop["sim_phase_deg"], mk, color=c, ms=4)
    a1.axhline(1.0 / math.sqrt(2.0), color="grey", lw=0.6)
    a1.set_ylabel("|F_h / F_r|")
    a1.legend(fontsize=7)
    a1.set_title(
        f"Closed loop G_f: hand ({tf['human']}), m_md = {tf['m_md_kg']:g} kg "
        "(rigid D = 100 is unstable: no simulated points)"
    )
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("frequency (Hz)")
    fig.tight_layout()
    path = os.path.join(out_dir, "transfer_function.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    paths.append(path)
    return paths
