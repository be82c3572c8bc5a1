"""`cosim bench` provider: powertrain steps per second (pure Python) and the process's peak memory.

`powertrain_steps_per_s` is wall-clock (what a mission sees); `powertrain_steps_per_cpu_s` counts
this process's CPU time only, so it stays meaningful when other work shares the cores.
"""

from __future__ import annotations

import time

from cosim.bench.runner import peak_rss_MiB
from powertrain.model import Powertrain


def _profile(i: int) -> tuple[float, float, bool]:
    """A repeating 100 s demand cycle over every regime: taxi, take-off, climb, cruise, regen."""
    t = (i % 12_000) / 120.0
    if t < 10.0:
        return 8e3, 0.0, True
    if t < 25.0:
        return 200e3, 35.0, True
    if t < 50.0:
        return 150e3, 45.0, False
    if t < 80.0:
        return 85e3, 60.0, False
    return -25e3, 60.0, False


def bench(quick: bool) -> dict[str, float | int | str]:
    n = 120_000 if quick else 600_000
    inputs = [_profile(i) for i in range(12_000)]
    pt = Powertrain()
    step = pt.step
    dt = 1.0 / 120.0
    # warm up
    for i in range(2_000):
        pd, tas, gnd = inputs[i % 12_000]
        step(dt, pd, tas, gnd)
    best = 0.0
    best_cpu = 0.0
    reps = 3
    per = n // reps
    for _ in range(reps):
        t0 = time.perf_counter()
        c0 = time.process_time()
        for i in range(per):
            pd, tas, gnd = inputs[i % 12_000]
            step(dt, pd, tas, gnd)
        el = time.perf_counter() - t0
        cpu = time.process_time() - c0
        best = max(best, per / el)
        best_cpu = max(best_cpu, per / cpu) if cpu > 0 else best_cpu
    audit = pt.audit()
    return {
        "powertrain_steps_per_s": round(best),
        "powertrain_step_us": round(1e6 / best, 2),
        # per second of this process's CPU time: the code's speed when other processes share the cores
        "powertrain_steps_per_cpu_s": round(best_cpu),
        "powertrain_audit_residual_rel": float(f"{audit.residual_rel:.3g}"),
        "powertrain_peak_rss_MiB": peak_rss_MiB(),
    }
