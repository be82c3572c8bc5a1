"""`cosim foxglove`: stream a run on the bus live to Foxglove (its WebSocket protocol).

Connects to the host's Zenoh endpoint (default tcp/127.0.0.1:7447), reads the host's frames
and events as the web view does, and serves them on ws://127.0.0.1:8765 (web/foxglove_live.py).
`cosim run --foxglove PORT` starts one beside its run.
"""

from __future__ import annotations

import argparse
import json
import sys

from cosim.contracts.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    from cosim.bus import DEFAULT_ENDPOINT, add_bus_arguments

    p = sub.add_parser(
        "foxglove",
        help="stream a run on the bus live to Foxglove (WebSocket), for its plots, zoom and pan",
        description=(
            "Serve a run already on the bus on the Foxglove WebSocket protocol: the host's "
            "powertrain, aircraft, lever state, scene, intent and events, on the topics of a "
            "recording (docs/foxglove-layout.json plots them)."
        ),
    )
    add_bus_arguments(p, listen_default=None, connect_default=[DEFAULT_ENDPOINT])
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface the server binds (default 127.0.0.1; 0.0.0.0 = every interface)",
    )
    p.add_argument("--port", type=int, default=8765, help="server port (default 8765)")
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after this many wall-clock seconds (default: until Ctrl-C)",
    )
    p.add_argument("--json", action="store_true", help="print what was streamed at the end")
    p.set_defaults(func=run)


def check_port(host: str, port: int) -> None:
    """The port must be free now (`cosim.host.processes.port_free`: as a listening server binds
    it)."""
    from cosim.host.processes import port_free

    if not 0 < port < 65536:
        raise UserError(f"--port {port}: must be in 1..65535")
    if not port_free(port, host):
        raise UserError(f"cannot serve Foxglove on {host}:{port}: the port is in use")


def run(args: argparse.Namespace) -> int:
    from cosim.bus import config_from_namespace
    from cosim.commands.web import wait
    from web.foxglove_live import FoxgloveBridge

    check_port(args.host, args.port)
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration {args.duration:g}: must be > 0")
    cfg = config_from_namespace(args)
    try:
        bridge = FoxgloveBridge(cfg, args.host, args.port)
    except RuntimeError as exc:  # the SDK's server could not start (its FoxgloveError)
        raise UserError(f"cannot serve Foxglove on {args.host}:{args.port}: {exc}") from None
    bridge.start()
    try:
        print(
            f"cosim foxglove: run {cfg.run!r} on {bridge.url} (Foxglove: Open connection > "
            "Foxglove WebSocket; layout docs/foxglove-layout.json)",
            file=sys.stderr,
            flush=True,
        )
        wait(args.duration)
    finally:
        bridge.close()
    print("cosim foxglove: stopped", file=sys.stderr)
    if args.json:
        print(json.dumps(bridge.stats()), flush=True)
    return 0
