"""Benchmark provider for `cosim bench`: the 10 kHz lever kernel's speed and memory."""

from __future__ import annotations

import time

from cosim.bench.runner import peak_rss_MiB
from cosim.contracts.messages import Friction, Graininess, HapticScene, ReturnForce
from lever.device import SimLever


def bench(quick: bool) -> dict[str, float | int | str]:
    """`lever_steps_per_s`: control ticks per second of one SimLever on one core, every pattern
    active, advanced in 10 ms chunks as the lever controller does (incl. set_scene each chunk)."""
    scene = HapticScene(
        friction=Friction(),
        graininess=Graininess(start_m=0.03, end_m=0.12),
        return_force=ReturnForce(force_N=5.0, onset_m=0.1),
    )
    lev = SimLever(position0_m=0.03)
    lev.set_scene(scene)
    lev.advance(100, 0.03)  # compile / load the cache outside the timing
    chunks = 2_000 if quick else 20_000
    t0 = time.perf_counter()
    for c in range(chunks):
        lev.set_scene(scene)
        lev.advance(100, 0.03 + 0.09 * ((c // 300) % 2))
    dt = time.perf_counter() - t0
    big = SimLever(position0_m=0.03)
    big.set_scene(scene)
    t1 = time.perf_counter()
    big.advance(2_000_000 if quick else 10_000_000, 0.05)
    kernel_rate = (2_000_000 if quick else 10_000_000) / (time.perf_counter() - t1)
    return {
        "lever_steps_per_s": int(chunks * 100 / dt),
        "lever_kernel_steps_per_s": int(kernel_rate),
        "lever_realtime_factor": round(chunks * 100 / dt / 10_000, 1),
        "lever_peak_rss_MiB": peak_rss_MiB(),
    }
