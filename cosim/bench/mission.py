"""Mission benchmarks for `cosim bench`: how many times faster than real time a mission flies.

- `mission_rt_factor_inprocess`: the default mission (quick: the short one), in-process, lever
  kernel at 10 kHz, no recording: simulated time / wall time of the loop (setup excluded), the
  best of three runs (quick: one); `mission_rt_factor_inprocess_median` is their median. This
  virtual machine shares its host: the same run here took from 0.68 to 1.0 s within a minute,
  so a single run says more about the neighbours than about the code; the best of three is
  what the code does when left alone (as timeit reports its minimum).
- `mission_rt_factor_inprocess_cpu`: the same against the process's CPU time (setup included),
  for a machine that other work shares.
- `mission_rt_factor_inprocess_recorded`: the same with the MCAP recording on.
- `mission_rt_factor_lockstep`: lockstep over Zenoh with `cosim lever` in a subprocess on
  loopback (exchange at 100 Hz), the short mission (quick: its first 30 s).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from cosim.host.mission import run_mission


def _factor(summary: dict) -> float:
    return round(summary["sim_time_s"] / max(summary["wall_time_s"], 1e-9), 1)


def bench(quick: bool) -> dict[str, float | int | str]:
    name = "short" if quick else "default"
    run_mission("short", mode="in-process", max_time_s=1.0)  # compile the lever kernel first
    runs: list[tuple[dict, float]] = []
    for _ in range(1 if quick else 3):
        cpu0 = time.process_time()
        s = run_mission(name, mode="in-process").summary
        runs.append((s, time.process_time() - cpu0))
    factors = sorted(_factor(s) for s, _ in runs)
    s, cpu_s = runs[0]
    out: dict[str, float | int | str] = {
        "mission_scenario": name,
        "mission_sim_time_s": s["sim_time_s"],
        "mission_rt_factor_inprocess": factors[-1],
        "mission_rt_factor_inprocess_median": factors[len(factors) // 2],
        # the first run against this process's CPU time (setup included): what the loop
        # achieves with a core to itself, when other work shares the machine
        "mission_rt_factor_inprocess_cpu": round(s["sim_time_s"] / cpu_s, 1),
    }
    with tempfile.TemporaryDirectory() as d:
        rec = Path(d) / "bench.mcap"
        s = run_mission(name, mode="in-process", record=rec).summary
        out["mission_rt_factor_inprocess_recorded"] = _factor(s)
        out["mission_recording_MiB"] = round(rec.stat().st_size / 2**20, 2)
    s = run_mission(
        "short", mode="lockstep", max_time_s=30.0 if quick else None, run_id="bench-mission"
    ).summary
    out["mission_rt_factor_lockstep"] = _factor(s)
    link = s["bus"].get("link", {})
    for k in ("exchange_p50_us", "exchange_p99_us"):
        if k in link:
            out[f"mission_lockstep_{k}"] = link[k]
    return out
