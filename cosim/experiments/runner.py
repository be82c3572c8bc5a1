"""Workload experiments: definition, trials, runner, metrics, statistics, report and plots.

An experiment is a set of factors (cues on or off, pattern parameter sets, hand set a/b/c,
pilot parameters, scenario variants, failure timing), crossed into conditions, each run
`repetitions` times with its own seed. A trial is one mission, run in-process with
`cosim.host.mission.run_mission` and the workload pilot of `cosim.experiments.workload_pilot`, measured by an
observer at every exchange step. Defined in TOML (`load_experiment`) or in Python
(`Experiment(...)`); docs/experiments.md lists every field.

Reproducible: a trial's seed is a hash of the experiment seed, the condition and the
repetition, never of the order or of the worker that ran it, so the same definition gives the
same rows with any `jobs`. Resumable: each finished trial is written as one JSON file
(atomically), and a rerun into the same directory skips the trials already there.

Outputs in the run directory: `results.csv` (one row per trial, pandas reads it),
`summary.csv` (per condition and metric: n, mean, sd, 95 % CI), `effects.csv` (the contrast
factor's effect sizes), `report.md`, `report.html`, `<name>.png` and `plots/<metric>.png`.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.contracts.errors import UserError
from cosim.experiments.definition import Experiment, Trial
from cosim.experiments.report import write_report
from cosim.experiments.results import atomic_write, decode_row, encode_row, write_results
from cosim.experiments.trials import check_scenarios, run_human_trial, run_trial
from cosim.scaleout.cluster import Shard, version_tag, worker_identity
from cosim.scaleout.executor import Executor, PoolExecutor

# --- the runner ----------------------------------------------------------------------------


class Progress:
    """A progress bar on stderr: redrawn in place on a terminal, a line per trial otherwise."""

    def __init__(self, total: int, done: int = 0, stream: Any = None, enabled: bool = True) -> None:
        self.total = total
        self.done = done
        self.start_done = done
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.failed = 0

    def update(self, label: str = "", ok: bool = True) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        if not self.enabled:
            return
        width = 30
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * round(frac * width) + "." * (width - round(frac * width))
        ran = self.done - self.start_done
        el = time.perf_counter() - self.t0
        eta = el / ran * (self.total - self.done) if ran else 0.0
        fail = f", {self.failed} failed" if self.failed else ""
        text = (
            f"[{bar}] {self.done}/{self.total} trials{fail}  {el:5.0f} s  eta {eta:4.0f} s  {label}"
        )
        if self.tty:
            self.stream.write("\r\x1b[K" + text[:160])
            if self.done >= self.total:
                self.stream.write("\n")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()


@dataclass
class ExperimentRun:
    """What `run_experiment` did: the run directory, its rows and the trial counts."""

    out_dir: Path
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    failed: int
    report_path: Path
    figure_path: Path | None
    trials_wall_s: float = 0.0
    """Wall time of the trials alone (worker start-up included, the report not)."""


def _prepare_dir(exp: Experiment, out_dir: Path, fresh: bool) -> dict[str, dict[str, Any]]:
    """Create or reopen the run directory; return the finished rows by trial id."""
    trials_dir = out_dir / "trials"
    marker = out_dir / "experiment.json"
    if fresh and trials_dir.exists():
        for f in trials_dir.glob("*.json"):
            f.unlink()
    if marker.exists() and not fresh:
        try:
            old = json.loads(marker.read_text("utf-8"))
        except (OSError, json.JSONDecodeError):
            old = {}
        if old.get("digest") != exp.digest():
            raise UserError(
                f"experiment {exp.source}: the run directory {out_dir} holds trials of a "
                "different definition; give another --out or --fresh to start over"
            )
    trials_dir.mkdir(parents=True, exist_ok=True)
    atomic_write(
        marker,
        json.dumps({"digest": exp.digest(), "definition": exp.canonical()}, indent=2, default=str),
    )
    done: dict[str, dict[str, Any]] = {}
    for f in sorted(trials_dir.glob("*.json")):
        try:
            row = decode_row(f.read_text("utf-8"))
        except (OSError, json.JSONDecodeError):
            continue  # a file cut short by a crash: that trial runs again
        if row.get("status") == "ok":
            done[row["trial_id"]] = row
    return done


def _error_row(trial: Trial, exc: BaseException) -> dict[str, Any]:
    return {
        "trial_id": trial.trial_id,
        "order": trial.order,
        "condition": trial.label,
        "condition_index": trial.condition_index,
        "rep": trial.rep,
        "seed": trial.seed,
        **{k: v for k, v in trial.condition.items()},
        "status": "error",
        "error": f"{type(exc).__name__}: {exc}",
    }


def _worker(args: tuple[Experiment, Trial, Callable[..., dict[str, Any]]]) -> dict[str, Any]:
    """One trial on whatever worker runs it; the row names that worker and its code version."""
    exp, trial, fn = args
    try:
        row = fn(exp, trial)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a failed trial is a row, not the end of the experiment
        row = _error_row(trial, exc)
    return {**row, **worker_identity()}


def _lost(
    args: tuple[Experiment, Trial, Callable[..., dict[str, Any]]], exc: BaseException
) -> dict[str, Any]:
    """A trial whose worker died more often than the cluster retries it: a failed row."""
    return {**_error_row(args[1], exc), "worker_host": "", "code_version": ""}


def merge_runs(exp: Experiment, out: Path, sources: list[Path]) -> int:
    """Copy the finished trials of other run directories of the same definition into `out`.

    For shards run on several machines: each source must hold trials of this very definition
    (its `experiment.json` digest); a trial already in `out` is kept, never written twice.
    """
    copied = 0
    for src in sources:
        marker = src / "experiment.json"
        try:
            digest = json.loads(marker.read_text("utf-8")).get("digest")
        except (OSError, json.JSONDecodeError):
            raise UserError(
                f"--merge {src}: not a run directory (no readable experiment.json)"
            ) from None
        if digest != exp.digest():
            raise UserError(f"--merge {src}: its trials are of another experiment definition")
        for f in sorted((src / "trials").glob("*.json")):
            dest = out / "trials" / f.name
            if dest.exists():
                continue
            try:
                row = decode_row(f.read_text("utf-8"))
            except (OSError, json.JSONDecodeError):
                continue  # a file cut short: that trial runs again
            if row.get("status") == "ok":
                shutil.copyfile(f, dest)
                copied += 1
    return copied


def run_experiment(
    exp: Experiment,
    out_dir: str | Path | None = None,
    jobs: int | None = None,
    progress: bool = True,
    fresh: bool = False,
    trial_fn: Callable[[Experiment, Trial], dict[str, Any]] = run_trial,
    max_trials: int | None = None,
    stream: Any = None,
    executor: Executor | None = None,
    shard: Shard | None = None,
    merge: list[Path] | tuple[Path, ...] = (),
) -> ExperimentRun:
    """Run every trial not yet in `out_dir`, then write results, summary, report and plots.

    The trials run on `executor` (default: a local pool of `jobs` processes, the machine's
    cores); `shard` keeps only this machine's part of the trials; `merge` first copies the
    finished trials of other run directories (other shards); `max_trials` stops after that
    many new trials (for a partial run; the rest run on the next call). Rows are written here,
    as they arrive, whatever runs them.
    """
    out = Path(out_dir) if out_dir is not None else Path("experiments") / exp.name
    check_scenarios(exp)
    done = _prepare_dir(exp, out, fresh)
    if merge:
        merge_runs(exp, out, [Path(m) for m in merge])
        done = _prepare_dir(exp, out, False)
    trials = exp.trials()
    mine = shard.take(trials) if shard is not None else trials
    todo = [t for t in mine if t.trial_id not in done]
    if max_trials is not None:
        todo = todo[:max_trials]
    executor = executor or PoolExecutor(max(1, int(jobs or os.cpu_count() or 1)))
    version = version_tag()
    skipped = len(mine) - len([t for t in mine if t.trial_id not in done])
    bar = Progress(len(mine), skipped, stream, progress)
    ran = failed = 0
    stream = stream or sys.stderr
    if progress and done:
        stream.write(f"resuming: {len(done)} of {len(trials)} trials already done in {out}\n")

    written: set[str] = set()

    def keep(row: dict[str, Any]) -> None:
        nonlocal ran, failed
        if row["trial_id"] in written:
            return  # never written twice, whatever an executor delivered
        written.add(row["trial_id"])
        if row.get("code_version") not in (version, ""):
            raise UserError(
                f"worker {row.get('worker_host')} ran flightdeck-cosim {row.get('code_version')}, "
                f"this process {version}: its trial {row['trial_id']} is not kept"
            )
        ok = row.get("status") == "ok"
        ran += 1
        failed += 0 if ok else 1
        atomic_write(out / "trials" / f"{row['trial_id']}.json", encode_row(row))
        if ok:
            done[row["trial_id"]] = row
        elif progress:
            stream.write(f"\ntrial {row['trial_id']} ({row['condition']}) failed: {row['error']}\n")
        bar.update(row.get("condition", ""), ok)

    t_start = time.perf_counter()
    if progress and executor.dashboard:
        stream.write(f"{executor.label}: dashboard {executor.dashboard}\n")
    items = [(exp, t, trial_fn) for t in todo]
    with contextlib.closing(executor.map_unordered(_worker, items, _lost)) as results:
        for row in results:
            keep(row)
    trials_wall_s = time.perf_counter() - t_start
    rows = [
        done[t.trial_id]
        for t in sorted(trials, key=lambda t: (t.condition_index, t.rep))
        if t.trial_id in done
    ]
    write_results(out / "results.csv", rows)
    report_path, fig = write_report(exp, out, rows, total=len(trials))
    return ExperimentRun(out, rows, ran, skipped, failed, report_path, fig, trials_wall_s)


# --- results, statistics, report -----------------------------------------------------------


def run_human_experiment(
    exp: Experiment,
    out_dir: str | Path | None = None,
    source: str = "web",
    run_id: str = "default",
    fresh: bool = False,
    **kwargs: Any,
) -> ExperimentRun:
    """The experiment with a person at the lever: trials one at a time, in the random order."""
    out = (
        Path(out_dir) if out_dir is not None else Path("experiments") / f"{exp.name}-human-{source}"
    )
    fn = functools.partial(run_human_trial, source=source, run_id=run_id, **kwargs)
    return run_experiment(exp, out, jobs=1, progress=True, fresh=fresh, trial_fn=fn)
