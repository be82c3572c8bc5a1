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
import dataclasses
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
from cosim.experiments import studies
from cosim.experiments.definition import Experiment, Trial
from cosim.experiments.percept_trial import run_trial
from cosim.experiments.provenance import check_resume, git_describe, run_fingerprint
from cosim.experiments.report import write_report
from cosim.experiments.results import atomic_write, decode_row, encode_row, write_results
from cosim.experiments.sessions import participant_order
from cosim.experiments.trials import check_scenarios, run_human_trial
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
    fingerprint = run_fingerprint(exp)
    if marker.exists() and not fresh:
        _check_marker(exp, marker, out_dir, fingerprint)
    trials_dir.mkdir(parents=True, exist_ok=True)
    record = {
        "digest": exp.digest(),
        "definition": exp.canonical(),
        "fingerprint": fingerprint,
        "git_describe": git_describe(),
    }
    atomic_write(marker, json.dumps(record, indent=2, default=str))
    done: dict[str, dict[str, Any]] = {}
    for f in sorted(trials_dir.glob("*.json")):
        try:
            row = decode_row(f.read_text("utf-8"))
        except (OSError, json.JSONDecodeError):
            continue  # a file cut short by a crash: that trial runs again
        if row.get("status") == "ok":
            done[row["trial_id"]] = row
    return done


def _check_marker(exp: Experiment, marker: Path, out_dir: Path, fingerprint: dict) -> None:
    """Refuse a run directory made with another definition, code, scenario or pilot."""
    try:
        old = json.loads(marker.read_text("utf-8"))
    except (OSError, json.JSONDecodeError):
        old = {}

    def fail(msg: str) -> UserError:
        return UserError(
            f"experiment {exp.source}: {msg}; give another --out or --fresh to start over"
        )

    if old.get("digest") != exp.digest():
        raise fail(f"the run directory {out_dir} holds trials of a different definition")
    if "fingerprint" not in old:
        raise fail(f"the run directory {out_dir} holds trials with no code fingerprint")
    check_resume(old["fingerprint"], fingerprint, str(out_dir), fail)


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


def _fingerprint_of(run_dir: Path) -> Any:
    try:
        return json.loads((run_dir / "experiment.json").read_text("utf-8")).get("fingerprint")
    except (OSError, json.JSONDecodeError):
        return None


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
        if _fingerprint_of(src) != _fingerprint_of(out):
            raise UserError(
                f"--merge {src}: its trials were made with other code, scenarios or pilot "
                "parameters (experiment.json fingerprint)"
            )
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
    ablations: bool = False,
    sensitivity: bool = False,
    sensitivity_repetitions: int | None = 2,
    participant_index: int | None = None,
    executor: Executor | None = None,
    shard: Shard | None = None,
    merge: list[Path] | tuple[Path, ...] = (),
) -> ExperimentRun:
    """Run every trial not yet in `out_dir`, then write results, summary, report and plots.

    The trials run on `executor` (default: a local pool of `jobs` processes, the machine's
    cores); `shard` keeps only this machine's part of the trials; `merge` first copies the
    finished trials of other run directories (other shards); rows are written here, as they
    arrive, whatever runs them. `max_trials` stops after that many
    new trials (for a partial run; the rest run on the next call). `ablations` and
    `sensitivity` run the built-in ablations and the sweep over the pilot's assumed figures
    into subdirectories and add them to the report. `participant_index`: the trials in that
    participant's counterbalanced order of the conditions (a balanced Latin square).
    """
    out = Path(out_dir) if out_dir is not None else Path("experiments") / exp.name
    check_scenarios(exp)
    done = _prepare_dir(exp, out, fresh)
    if merge:
        merge_runs(exp, out, [Path(m) for m in merge])
        done = _prepare_dir(exp, out, False)
    if exp.record_trials and trial_fn is run_trial:
        (out / "recordings").mkdir(exist_ok=True)
        trial_fn = functools.partial(run_trial, record_dir=str(out / "recordings"))
    trials = exp.trials()
    if participant_index is not None:
        trials = _counterbalanced(trials, participant_index)
    mine = shard.take(trials) if shard is not None else trials
    todo = [t for t in mine if t.trial_id not in done]
    if max_trials is not None:
        todo = todo[:max_trials]
    own_executor = executor is None
    executor = executor or PoolExecutor(max(1, int(jobs or os.cpu_count() or 1)))
    skipped = len(mine) - len([t for t in mine if t.trial_id not in done])
    stream = stream or sys.stderr
    if progress and done:
        stream.write(f"resuming: {len(done)} of {len(trials)} trials already done in {out}\n")
    keep = _Keeper(out, done, Progress(len(mine), skipped, stream, progress), progress, stream)
    t_start = time.perf_counter()
    _run_todo(executor, exp, todo, trial_fn, keep, stream if progress else None)
    trials_wall_s = time.perf_counter() - t_start
    rows = [
        done[t.trial_id]
        for t in sorted(trials, key=lambda t: (t.condition_index, t.rep))
        if t.trial_id in done
    ]
    write_results(out / "results.csv", rows)
    kw = {"jobs": jobs, "progress": progress, "stream": stream}
    if not own_executor:
        kw["executor"] = executor  # the studies' trials run where the main ones did
    extra = studies.run_studies(
        exp, out, rows, run_experiment, ablations, sensitivity, sensitivity_repetitions, **kw
    )
    report_path, fig = write_report(exp, out, rows, total=len(trials), extra=extra)
    return ExperimentRun(out, rows, keep.ran, skipped, keep.failed, report_path, fig, trials_wall_s)


class _Keeper:
    """Writes each finished row as it arrives, once, and counts; refuses rows of other code."""

    def __init__(
        self,
        out: Path,
        done: dict[str, dict[str, Any]],
        bar: Progress,
        progress: bool,
        stream: Any,
    ) -> None:
        self.out, self.done, self.bar = out, done, bar
        self.progress, self.stream = progress, stream
        self.version = version_tag()
        self.written: set[str] = set()
        self.ran = self.failed = 0

    def __call__(self, row: dict[str, Any]) -> None:
        if row["trial_id"] in self.written:
            return  # never written twice, whatever an executor delivered
        self.written.add(row["trial_id"])
        if row.get("code_version") not in (self.version, ""):
            raise UserError(
                f"worker {row.get('worker_host')} ran flightdeck-cosim {row.get('code_version')}, "
                f"this process {self.version}: its trial {row['trial_id']} is not kept"
            )
        ok = row.get("status") == "ok"
        self.ran += 1
        self.failed += 0 if ok else 1
        atomic_write(self.out / "trials" / f"{row['trial_id']}.json", encode_row(row))
        if ok:
            self.done[row["trial_id"]] = row
        elif self.progress:
            self.stream.write(
                f"\ntrial {row['trial_id']} ({row['condition']}) failed: {row['error']}\n"
            )
        self.bar.update(row.get("condition", ""), ok)


def _run_todo(
    executor: Executor,
    exp: Experiment,
    todo: list[Trial],
    trial_fn: Callable[[Experiment, Trial], dict[str, Any]],
    keep: _Keeper,
    stream: Any,
) -> None:
    """The trials on the executor, each row kept as it arrives (Ctrl-C keeps what finished)."""
    if stream is not None and executor.dashboard:
        stream.write(f"{executor.label}: dashboard {executor.dashboard}\n")
    items = [(exp, t, trial_fn) for t in todo]
    with contextlib.closing(executor.map_unordered(_worker, items, _lost)) as results:
        for row in results:
            keep(row)


def _counterbalanced(trials: list[Trial], participant_index: int) -> list[Trial]:
    """The trials grouped by condition, conditions in the participant's Latin-square order."""
    by_cond: dict[int, list[Trial]] = {}
    for t in trials:
        by_cond.setdefault(t.condition_index, []).append(t)
    order = participant_order(sorted(by_cond), participant_index)
    ranked = [t for ci in order for t in sorted(by_cond[ci], key=lambda t: t.rep)]
    return [dataclasses.replace(t, order=i) for i, t in enumerate(ranked)]


# --- results, statistics, report -----------------------------------------------------------


def run_human_experiment(
    exp: Experiment,
    out_dir: str | Path | None = None,
    source: str = "web",
    run_id: str = "default",
    fresh: bool = False,
    participant: str | None = None,
    participant_index: int | None = None,
    tlx: bool = False,
    **kwargs: Any,
) -> ExperimentRun:
    """The experiment with a person at the lever: trials one at a time, in the random order, or
    in the participant's counterbalanced order (`participant_index`); `tlx` asks the NASA-TLX
    after each trial. Each participant has a run directory of their own by default."""
    name = f"{exp.name}-human-{source}" + (f"-{participant}" if participant else "")
    out = Path(out_dir) if out_dir is not None else Path("experiments") / name
    fn = functools.partial(
        run_human_trial, source=source, run_id=run_id, participant=participant, tlx=tlx, **kwargs
    )
    return run_experiment(
        exp, out, jobs=1, progress=True, fresh=fresh, trial_fn=fn,
        participant_index=participant_index,
    )  # fmt: skip
