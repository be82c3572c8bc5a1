"""The `cosim` command line: one entry point, one module a subcommand.

Each subcommand lives in `cosim/commands/<name>.py` and exposes
`register(subparsers) -> None`, which adds its parser and sets `func(args) -> int`.
A module listed here that is missing is left out of the help rather than breaking it.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from cosim import __version__
from cosim.contracts.errors import UserError

# Order is the order in `cosim --help`.
COMMANDS = [
    "run",
    "lever",
    "web",
    "foxglove",
    "replay",
    "export",
    "paper",
    "experiment",
    "check_lever",
    "bench",
    "validate",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cosim",
        description=(
            "Co-simulation of a serial-hybrid aircraft's flight deck around a haptic power "
            "lever: JSBSim aircraft, hybrid powertrain, 10 kHz haptic lever, Zenoh bus, "
            "browser view."
        ),
    )
    parser.add_argument("--version", action="version", version=f"cosim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"cosim.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"cosim.commands.{name}":
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.process_entry = argv is None  # this process's own command line: it exits next
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"cosim: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
