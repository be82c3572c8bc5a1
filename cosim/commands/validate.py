"""`cosim validate [--json] [--only GROUPS]`: the model's figures beside independent references.

A thin front end: the figures come from `powertrain/validation.py` (cell against the committed
PyBaMM curves, pack, engine, motor) and `aircraft/validation.py` (JSBSim flights: take-off
roll, climb, cruise, stall; the default mission with the powertrain in the loop: ratings,
powera, energy books). Prints a table, or with `--json` one object a figure (group, name,
model, reference, unit, source, error, error_unit, bound, low, high, ok). Exit 0 when every
bounded figure is within its bound, 1 when one is not.
"""

from __future__ import annotations

import argparse
import json
import sys

from cosim.contracts.errors import UserError

GROUPS = ("cell", "pack", "engine", "motor", "aircraft", "mission")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate",
        help="the model's figures beside their references (PyBaMM, datasheets, published)",
        description="Compute every validation figure and print it with its reference and error.",
    )
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument(
        "--only",
        default=",".join(GROUPS),
        metavar="GROUPS",
        help=f"comma-separated groups among {', '.join(GROUPS)} (default: all; "
        "aircraft and mission fly JSBSim, a minute or more each)",
    )
    p.set_defaults(func=run)


def _groups(text: str) -> tuple[str, ...]:
    groups = tuple(g.strip() for g in text.split(",") if g.strip())
    bad = [g for g in groups if g not in GROUPS]
    if bad or not groups:
        raise UserError(
            f"validate --only: unknown group {', '.join(bad) or repr(text)}; "
            f"expected some of {', '.join(GROUPS)}"
        )
    return groups


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    return f"{x:.4g}"


def run(args: argparse.Namespace) -> int:
    from powertrain.validation import figures as powertrain_figures

    groups = _groups(args.only)
    figs = [f for f in powertrain_figures() if f.group in groups]
    if "aircraft" in groups:
        from aircraft.validation import figures as aircraft_figures

        figs += aircraft_figures()
    if "mission" in groups:
        from aircraft.validation import mission_figures

        figs += mission_figures()
    if args.json:
        print(json.dumps([f.as_dict() for f in figs], indent=1))
    else:
        print("| group | figure | model | reference | unit | error | bound | ok | source |")
        print("|---|---|---|---|---|---|---|---|---|")
        for f in figs:
            if f.bound is not None:
                bound = f"±{f.bound:g} {f.error_unit}"
            elif f.low is not None and f.high is not None:
                bound = f"{_fmt(f.low)}-{_fmt(f.high)} {f.unit}"
            elif f.high is not None:
                bound = f"<= {_fmt(f.high)} {f.unit}"
            elif f.low is not None:
                bound = f">= {_fmt(f.low)} {f.unit}"
            else:
                bound = "-"
            err = f"{_fmt(f.error)} {f.error_unit}" if f.error is not None else "-"
            print(
                f"| {f.group} | {f.name} | {_fmt(f.model)} | {_fmt(f.reference)} | {f.unit} "
                f"| {err} | {bound} | {'yes' if f.ok else 'NO'} | {f.source} |"
            )
    bad = [f for f in figs if not f.ok]
    if bad:
        print(
            f"cosim validate: {len(bad)} figure(s) outside their bound: "
            + "; ".join(f"{f.group} {f.name}" for f in bad),
            file=sys.stderr,
        )
        return 1
    return 0
