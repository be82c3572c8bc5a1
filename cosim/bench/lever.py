"""Benchmark provider for `cosim bench`: the 10 kHz lever kernel's speed and memory.

- `lever_kernel_load_s` (`_cpu_s`): loading the cached compiled kernel (or compiling it, the first
  time after an edit of its sources), before any timing; `lever_kernel_loaded_in_timing` is True
  if a compiled version was added while a timed loop ran (it must stay False).
- `lever_steps_per_s`: SimLever advanced in 10 ms chunks as the lever controller does (incl.
  set_scene each chunk).
- `lever_kernel_steps_per_s`: the kernel in long calls (10 s of device time each) with every
  pattern active the whole time: friction, two bumps, grain and the return force, the hand
  sweeping the stroke (scene watchdog off, so the scene set once stays). The evidence that the
  patterns were rendered: a twin lever (same seed, scene and calls, bit-identical final state)
  runs with the trace on, and `lever_kernel_active_<pattern>_fraction` is the share of sampled
  ticks where that pattern's force was non-zero (bumps, grain and return force from the real
  pattern functions at the measured position; friction as the rest of the force reference).
- `lever_kernel_faded_steps_per_s`: the old figure's set-up, one long advance of a lever given
  its scene once with the watchdog on, so the scene fades to neutral after 75 ms and almost
  the whole run renders nothing (`lever_kernel_faded_level_max_N` at the end: 0). The two
  kernel figures are timed alternately, three times each: the best of each is reported, and
  `lever_kernel_active_over_faded` is the median of the three rounds' ratios.
"""

from __future__ import annotations

import time

import numpy as np

from cosim.bench.runner import peak_rss_MiB
from cosim.contracts.messages import Bump, Friction, Graininess, HapticScene, ReturnForce
from lever import kernel as K
from lever.device import DeviceParams, SimLever
from lever.patterns import bump_force_N, graininess_force_N, return_force_N

ACTIVE_SCENE = HapticScene(
    friction=Friction(coulomb_N=3.0, stiction_N=4.0, viscous_N_s_m=10.0),
    bumps=(Bump(center_m=0.05, max_N=4.0), Bump(center_m=0.09, max_N=4.0)),
    graininess=Graininess(max_N=2.0, start_m=0.02, end_m=0.13),
    return_force=ReturnForce(force_N=4.0, onset_m=0.11),
)
"""Every pattern on; their sum stays within the 20 N continuous limit over most of the stroke."""
FADED_SCENE = HapticScene(
    friction=Friction(),
    graininess=Graininess(start_m=0.03, end_m=0.12),
    return_force=ReturnForce(force_N=5.0, onset_m=0.1),
)
"""The scene of the old kernel figure (and of `lever_steps_per_s`)."""
SWEEP_M = (0.01, 0.14)
"""The hand's intent alternates between these at the end of each long call (13 mm/s)."""
CHUNK_TICKS = 100_000
"""Ticks per long call of the active-scene kernel run (10 s of device time)."""


def _levels_N(lev: SimLever) -> list[float]:
    """The current levels of the patterns its scene sets (friction, each bump, grain, return)."""
    s, p = lev._s, lev._p
    bumps = [K.S.BUMP + i for i in range(K.MAX_BUMPS) if p[K.P.BUMP_F_T + i] > 0.0]
    return [float(s[i]) for i in (K.S.FC, *bumps, K.S.GR, K.S.RET)]


def _active_lever() -> SimLever:
    lev = SimLever(DeviceParams(watchdog=False), seed=1, position0_m=SWEEP_M[0])
    lev.set_scene(ACTIVE_SCENE)
    return lev


def _run_active(lev: SimLever, n: int, trace: np.ndarray | None = None, on_chunk=None) -> None:
    for c in range(n // CHUNK_TICKS):
        lev.advance(CHUNK_TICKS, SWEEP_M[(c + 1) % 2], trace)
        if on_chunk is not None:
            on_chunk(trace)


def _time_active(n: int) -> tuple[float, SimLever]:
    lev = _active_lever()
    t0 = time.perf_counter()
    _run_active(lev, n)
    return n / (time.perf_counter() - t0), lev


def _time_faded(n: int) -> tuple[float, SimLever]:
    lev = SimLever(position0_m=0.03)
    lev.set_scene(FADED_SCENE)
    t0 = time.perf_counter()
    lev.advance(n, 0.05)
    return n / (time.perf_counter() - t0), lev


def active_evidence(n: int, every: int = 50) -> tuple[dict[str, float], np.ndarray]:
    """Run the twin of the timed active lever with the trace on: the share of sampled ticks
    (one in `every`) at which each pattern's force was non-zero, and its final state array."""
    lev = _active_lever()
    sc = ACTIVE_SCENE
    g, r = sc.graininess, sc.return_force
    assert g is not None and r is not None
    ret_w = lev.device.return_onset_width_m
    f_cont = lev.device.force_continuous_N
    trace = np.zeros((CHUNK_TICKS, K.TRACE_COLS))
    counts = {"friction": 0, "bumps": 0, "grain": 0, "return": 0}
    total = [0]

    def on_chunk(tr: np.ndarray) -> None:
        for x, f_ref in zip(tr[::every, K.TR.X], tr[::every, K.TR.FREF], strict=True):
            fb = sum(bump_force_N(x, b.center_m, b.width_m, b.max_N) for b in sc.bumps)
            fg = graininess_force_N(x, g.max_N, g.width_m, g.start_m, g.end_m)
            fr = return_force_N(x, r.force_N, r.onset_m, ret_w)
            total[0] += 1
            counts["bumps"] += abs(fb) > 1e-9
            counts["grain"] += abs(fg) > 1e-9
            counts["return"] += abs(fr) > 1e-9
            # the rest of the reference is friction (where the sum was not clamped)
            counts["friction"] += abs(f_ref) < f_cont and abs(f_ref - fb - fg - fr) > 1e-9

    _run_active(lev, n, trace, on_chunk)
    fractions = {k: round(v / max(total[0], 1), 4) for k, v in counts.items()}
    return fractions, lev._s.copy()


def bench(quick: bool) -> dict[str, float | int | str | bool]:
    cpu0 = time.process_time()
    load_s = K.load()
    load_cpu_s = time.process_time() - cpu0
    versions = K.compiled_versions()

    lev = SimLever(position0_m=0.03)
    lev.set_scene(FADED_SCENE)
    lev.advance(100, 0.03)
    chunks = 2_000 if quick else 20_000
    t0 = time.perf_counter()
    for c in range(chunks):
        lev.set_scene(FADED_SCENE)
        lev.advance(100, 0.03 + 0.09 * ((c // 300) % 2))
    dt = time.perf_counter() - t0

    n = 2_000_000 if quick else 10_000_000
    active, faded = [], []
    for _ in range(3):  # alternated, so that both see the same load
        rate, faded_lev = _time_faded(n)
        faded.append(rate)
        rate, active_lev = _time_active(n)
        active.append(rate)
    loaded_in_timing = K.compiled_versions() != versions

    fractions, twin_s = active_evidence(n)
    out: dict[str, float | int | str | bool] = {
        "lever_kernel_load_s": round(load_s, 3),
        "lever_kernel_load_cpu_s": round(load_cpu_s, 3),
        "lever_kernel_loaded_in_timing": loaded_in_timing,
        "lever_steps_per_s": int(chunks * 100 / dt),
        "lever_kernel_steps_per_s": int(max(active)),
        "lever_kernel_faded_steps_per_s": int(max(faded)),
        # the median of each round's pair (a faded run, then an active one, back to back)
        "lever_kernel_active_over_faded": round(
            float(np.median([a / f for a, f in zip(active, faded, strict=True)])), 3
        ),
        # at the end of the timed runs: every level of the active scene still on, all faded off
        "lever_kernel_active_level_min_N": round(min(_levels_N(active_lev)), 3),
        "lever_kernel_faded_level_max_N": round(max(_levels_N(faded_lev)), 3),
        "lever_kernel_active_twin_identical": bool(np.array_equal(twin_s, active_lev._s)),
    }
    for k, v in fractions.items():
        out[f"lever_kernel_active_{k}_fraction"] = v
    out["lever_realtime_factor"] = round(chunks * 100 / dt / 10_000, 1)
    out["lever_peak_rss_MiB"] = peak_rss_MiB()
    return out
