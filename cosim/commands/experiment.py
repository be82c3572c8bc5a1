"""`cosim experiment NAME_OR_FILE [--jobs N] [--out DIR]`: run a workload experiment.

Runs every trial not yet done in the output directory (in parallel over `--jobs` worker
processes, a progress bar on stderr), then writes results.csv, summary.csv, effects.csv,
report.md, report.html and the plots. Interrupted (Ctrl-C), it keeps the finished trials; the
same command resumes. `--human web|device` runs the trials one at a time in real time with a
person at the web view's virtual lever or at a real lever (docs/experiments.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim.contracts.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "experiment",
        help="run a workload experiment (built-in name or TOML file) and write its report",
        description=(
            "Run a workload experiment: its conditions x repetitions as in-process missions "
            "with the workload pilot, then results (one row per trial and per cue episode), a "
            "report with the time to notice each cue (from the pilot's percepts), means with "
            "bootstrap intervals, design-aware comparisons, and PNG plots. Resumable."
        ),
    )
    p.add_argument(
        "experiment",
        nargs="?",
        metavar="NAME_OR_FILE",
        help="a built-in experiment (e.g. haptic-vs-visual) or an experiment TOML file",
    )
    p.add_argument("--jobs", "-j", type=int, default=None, help="worker processes (default: cores)")
    p.add_argument("--out", default=None, help="run directory (default: experiments/NAME)")
    p.add_argument("--fresh", action="store_true", help="discard finished trials and start over")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--list", action="store_true", help="list the built-in experiments and exit")
    p.add_argument(
        "--max-trials", type=int, default=None, help="run at most this many new trials, then stop"
    )
    _scaleout_options(p)
    p.add_argument(
        "--human",
        choices=("web", "device"),
        default=None,
        help="a person flies each trial in real time: at the web view's virtual lever or a real lever",
    )
    p.add_argument("--run-id", default="default", help="bus run id for --human (flightdeck/<run>/)")
    p.add_argument(
        "--listen",
        default="tcp/127.0.0.1:7447",
        help="--human device: the endpoint the lever controller connects to",
    )
    p.add_argument(
        "--ablations",
        action="store_true",
        help="also run the built-in ablations (blind pilot, touch off, uninformative lever)",
    )
    p.add_argument(
        "--sensitivity",
        action="store_true",
        help="also sweep the pilot's assumed figures (glance interval, wall threshold, load)",
    )
    p.add_argument(
        "--sensitivity-repetitions",
        type=int,
        default=2,
        help="repetitions a condition for each sweep point (default 2)",
    )
    p.add_argument("--participant", default=None, help="--human: the participant's id")
    p.add_argument(
        "--participant-index",
        type=int,
        default=None,
        help="--human: the participant's number (0, 1, ...): their row of the balanced Latin "
        "square orders the conditions",
    )
    p.add_argument("--tlx", action="store_true", help="--human: ask the NASA-TLX after every trial")
    p.set_defaults(func=run)


def _scaleout_options(p: argparse.ArgumentParser) -> None:
    """--cluster, --cluster-config, --shard, --merge (docs/experiments.md, on a cluster)."""
    p.add_argument(
        "--cluster",
        default=None,
        metavar="SPEC",
        help="run the trials on Dask: local:N, tcp://HOST:PORT (a scheduler), or slurm|pbs|sge "
        "with --cluster-config (needs flightdeck-cosim[cluster]; docs/experiments.md)",
    )
    p.add_argument(
        "--cluster-config",
        default=None,
        metavar="FILE",
        help="TOML job template for --cluster slurm|pbs|sge (jobs, batch, [job])",
    )
    p.add_argument(
        "--shard",
        default=None,
        metavar="I/N",
        help="run only every N-th trial, starting at the I-th (N machines without a scheduler)",
    )
    p.add_argument(
        "--merge",
        action="append",
        default=[],
        metavar="DIR",
        help="first copy the finished trials of another run directory (another shard); repeatable",
    )


def run(args: argparse.Namespace) -> int:
    # imported when the command runs, not when `cosim` builds its parser (JSBSim, numba)
    from cosim.experiments.definition import builtin_experiments, load_experiment
    from cosim.experiments.runner import run_experiment, run_human_experiment
    from cosim.scaleout.cluster import make_executor, parse_shard

    if args.list:
        for name in builtin_experiments():
            e = load_experiment(name)
            print(f"{name}: {len(e.conditions())} conditions x {e.repetitions} repetitions")
        return 0
    if not args.experiment:
        raise UserError("experiment: give a built-in name or a TOML file (see --list)")
    if args.jobs is not None and args.jobs < 1:
        raise UserError(f"--jobs {args.jobs}: must be >= 1")
    if args.max_trials is not None and args.max_trials < 0:
        raise UserError(f"--max-trials {args.max_trials}: must be >= 0")
    shard = parse_shard(args.shard)
    if args.human and (args.cluster or shard or args.merge):
        raise UserError("--human runs one trial at a time here: no --cluster, --shard or --merge")
    if args.cluster_config and not args.cluster:
        raise UserError("--cluster-config: give --cluster slurm|pbs|sge with it")
    if args.sensitivity_repetitions < 1:
        raise UserError(f"--sensitivity-repetitions {args.sensitivity_repetitions}: must be >= 1")
    if args.participant_index is not None and args.participant_index < 0:
        raise UserError(f"--participant-index {args.participant_index}: must be >= 0")
    exp = load_experiment(args.experiment)
    if args.human:
        kw = {"listen": args.listen} if args.human == "device" else {}
        result = run_human_experiment(
            exp, args.out, source=args.human, run_id=args.run_id, fresh=args.fresh,
            participant=args.participant, participant_index=args.participant_index,
            tlx=args.tlx, **kw,
        )  # fmt: skip
    else:
        # the executor first: an unreachable scheduler or a bad template writes nothing
        executor = make_executor(args.cluster, args.jobs, args.cluster_config)
        try:
            result = run_experiment(
                exp,
                args.out,
                jobs=args.jobs,
                progress=not args.quiet,
                fresh=args.fresh,
                max_trials=args.max_trials,
                ablations=args.ablations,
                sensitivity=args.sensitivity,
                sensitivity_repetitions=args.sensitivity_repetitions,
                executor=executor,
                shard=shard,
                merge=[Path(m) for m in args.merge],
            )
        finally:
            executor.close()
    total = len(shard.take(exp.trials())) if shard else len(exp.trials())
    print(
        f"experiment {exp.name}{f' shard {shard}' if shard else ''}: "
        f"{len(result.rows)} of {total} trials done "
        f"({result.ran} run now, {result.skipped} kept from before, {result.failed} failed)",
        file=sys.stderr,
    )
    print(f"report: {result.report_path}")
    if result.figure_path:
        print(f"plot: {result.figure_path}")
    return 1 if result.failed else 0
