"""Benchmark of the experiment runner: trials per minute of the built-in `haptic-vs-visual`.

Runs the built-in experiment (quick: its first 4 trials in run order) into a temporary
directory with one worker per core (at most 2), as `cosim experiment haptic-vs-visual` does.
`experiment_trials_per_min` is over the trials (worker start-up included); the report and its
plots are timed apart (`experiment_report_s`), as is the simulated-to-wall ratio of a trial.
`experiment_trials_per_min_dask_local2` runs the same trials on a Dask LocalCluster of 2
workers (`--cluster local:2`, cluster start-up not counted, worker imports counted as the pool's
are), when the `cluster` extra is installed; `experiment_dask_vs_pool` is their ratio.
"""

from __future__ import annotations

import os
import tempfile
import time

from cosim.experiments.definition import load_experiment
from cosim.experiments.runner import run_experiment
from cosim.scaleout.cluster import make_executor


def bench(quick: bool) -> dict[str, float | int | str]:
    exp = load_experiment("haptic-vs-visual")
    jobs = max(1, min(os.cpu_count() or 1, 2))
    limit = 4 if quick else None
    with tempfile.TemporaryDirectory(prefix="cosim-bench-exp-") as tmp:
        t0 = time.perf_counter()
        run = run_experiment(exp, tmp, jobs=jobs, progress=False, max_trials=limit)
        wall = time.perf_counter() - t0
    n = run.ran
    rows = [r for r in run.rows if r.get("status") == "ok"]
    sim = sum(float(r["sim_time_s"]) for r in rows)
    trial_wall = sum(float(r["wall_s"]) for r in rows)
    return {
        "experiment_trials_per_min": round(60.0 * n / run.trials_wall_s, 2)
        if run.trials_wall_s > 0
        else 0.0,
        "experiment_trials": n,
        "experiment_trials_total": len(exp.trials()),
        "experiment_jobs": jobs,
        "experiment_wall_s": round(wall, 1),
        "experiment_report_s": round(wall - run.trials_wall_s, 1),
        "experiment_trial_sim_per_wall": round(sim / trial_wall, 1) if trial_wall else 0.0,
        "experiment_failed_trials": run.failed,
        **_dask(exp, limit, run),
    }


def _dask(exp, limit: int | None, pool_run) -> dict[str, float | int | str]:
    """The same trials on `--cluster local:2`; nothing when Dask is not installed."""
    try:
        import distributed  # noqa: F401  (the optional extra)
    except ImportError:
        return {
            "experiment_trials_per_min_dask_local2": "not installed (flightdeck-cosim[cluster])"
        }
    executor = make_executor("local:2")
    try:
        with tempfile.TemporaryDirectory(prefix="cosim-bench-dask-") as tmp:
            run = run_experiment(exp, tmp, progress=False, max_trials=limit, executor=executor)
    finally:
        executor.close()
    rate = 60.0 * run.ran / run.trials_wall_s if run.trials_wall_s > 0 else 0.0
    pool = 60.0 * pool_run.ran / pool_run.trials_wall_s if pool_run.trials_wall_s > 0 else 0.0
    return {
        "experiment_trials_per_min_dask_local2": round(rate, 2),
        "experiment_dask_vs_pool": round(rate / pool, 3) if pool else 0.0,
        "experiment_dask_failed_trials": run.failed,
    }
