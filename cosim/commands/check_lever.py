"""`cosim check-lever`: run the lever protocol's conformance checks against a device on the bus."""

from __future__ import annotations

import argparse
import json

from cosim import bus as busmod
from cosim.bus.pacing import realtime_scope, refresh_other_threads
from cosim.conformance.driver import check_lever
from cosim.conformance.rules import RULES, CheckParams

EXIT_FAIL = 1


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "check-lever",
        help="check that a lever device speaks the lever protocol (pass/fail report)",
        description=(
            "Find a lever device on the bus (its alive/device token), read its info, check its "
            "state messages' rate and ranges, apply test scenes (return force, bump, over-limit, "
            "invalid) and check the force it reports, stop the scenes and check it fades to "
            "neutral in time. Exit 0 if every check passes, 1 otherwise. "
            "Stop any host or lever controller on the same run first: their scenes would mix "
            "with the checker's. See docs/lever-protocol.md."
        ),
    )
    busmod.add_bus_arguments(p, listen_default=[busmod.DEFAULT_ENDPOINT], connect_default=None)
    p.add_argument(
        "--timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="seconds to wait for the device to appear (default 5)",
    )
    p.add_argument(
        "--rules",
        default=None,
        metavar="A,B",
        help="run only these rules, comma-separated (discovery and info always run), and only "
        "the windows they need: e.g. --rules fade while working on a device's fade (about 3 s "
        "instead of 14); the report is then a selection, not a conformance verdict",
    )
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.add_argument(
        "--no-rt",
        action="store_true",
        help="do not ask for the real-time scheduling class (SCHED_RR) while checking",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    cfg = busmod.config_from_namespace(args)
    rules = RULES if args.rules is None else tuple(r.strip() for r in args.rules.split(","))
    params = CheckParams(discovery_timeout_s=args.timeout, rules=rules)
    # the checker stamps what it receives and sends scenes on its own clock: in the real-time
    # class (as `cosim lever`), with Zenoh's threads below it, a loaded machine does not starve
    # it into losing a device's states (flake hunt, load 13: "633 of 995 states lost" with the
    # checker at nice 0); every thread is back in its class when the check ends
    with realtime_scope(enabled=not args.no_rt) as granted, busmod.open_bus(cfg) as bus:
        if granted == "rr":
            refresh_other_threads()  # Zenoh's threads, started by open_bus, below the loop
        report = check_lever(bus, params)
    print(json.dumps(report.to_dict(), indent=1) if args.json else report.format())
    return 0 if report.passed else EXIT_FAIL
