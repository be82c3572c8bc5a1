"""`cosim bench [--quick] [--json] [--only NAME ...]`: the project's benchmark figures."""

from __future__ import annotations

import argparse

from cosim.bench import runner as bench


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help="run the benchmarks and print their figures",
        description="Run every package's benchmarks (each in its own process) and print the figures.",
    )
    p.add_argument("--quick", action="store_true", help="shorter runs (less precise figures)")
    p.add_argument("--json", action="store_true", help="print one JSON object, a figure a key")
    p.add_argument(
        "--only",
        nargs="+",
        choices=sorted(set(bench.PROVIDERS.values())),
        help="run only these providers",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    figures = bench.run_all(args.quick, args.only)
    print(bench.dumps(figures) if args.json else bench.format_figures(figures))
    return 1 if any(k.endswith("_error") for k in figures) else 0
