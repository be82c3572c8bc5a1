"""`cosim paper [--json] [--out DIR] [--quick]`: the seed paper's section 3 on the simulated lever."""

from __future__ import annotations

import argparse
import json
import os

from cosim.contracts.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "paper",
        help="reproduce the seed paper's experiments (Figures 12-16) on the simulated lever",
        description=(
            "Run every panel of the seed paper's Figures 12-16 on the simulated 10 kHz device for "
            "the three hand sets, the sweep beyond the paper's optimum, the hand-coupling and "
            "handle studies, and the closed-loop transfer function against Eq. 42."
        ),
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", metavar="DIR", help="write the figures as PNG files into DIR")
    p.add_argument("--quick", action="store_true", help="shorter runs, fewer cases (for tests)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lever.paper import reproduce, write_figures

    if args.out:
        if os.path.exists(args.out) and not os.path.isdir(args.out):
            raise UserError(f"--out {args.out!r} exists and is not a directory")
        try:
            os.makedirs(args.out, exist_ok=True)
        except OSError as exc:
            raise UserError(f"cannot create --out directory {args.out!r}: {exc}") from None
    result = reproduce(quick=args.quick)
    if args.out:
        result["figures"] = write_figures(args.out, quick=args.quick, result=result)
    if args.json:
        print(json.dumps(result))
        return 0
    print("figure pattern     D_rad_s m_md_kg speed human rms_error_N peak_error_N stable")
    for r in result["panels"]:
        print(
            f"{r['figure']:<6} {r['pattern']:<10} {r['D_rad_s']:>7g} {r['m_md_kg']:>7g} "
            f"{r['speed_m_s']:>5g} {r['human']:>5} {r['rms_error_N']:>11.3f} "
            f"{r['peak_error_N']:>12.3f} {r['stable']}"
        )
    print("\nsweep (friction, 50 mm/s): D_rad_s m_md_kg human stable rms_error_N")
    for r in result["sweep"]:
        print(
            f"  {r['D_rad_s']:>7g} {r['m_md_kg']:>7g} {r['human']:>5} {r['stable']!s:>6} {r['rms_error_N']:.3f}"
        )
    for path in result.get("figures", []):
        print(f"wrote {path}")
    return 0
