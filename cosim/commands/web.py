"""`cosim web`: watch a run that is already on the bus in the browser, and fly it.

Connects to the host's Zenoh endpoint (default tcp/127.0.0.1:7447), subscribes to the run's
keys and serves the viser view on http://127.0.0.1:8080 (bind another interface with --host).
Several tabs, or several `cosim web` processes, can watch the same run.
"""

from __future__ import annotations

import argparse
import signal
import socket
import sys
import threading

from cosim.contracts.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    from cosim.bus import DEFAULT_ENDPOINT, add_bus_arguments

    p = sub.add_parser(
        "web",
        help="watch a run on the bus in the browser (viser), with controls and a virtual lever",
        description=(
            "Attach the browser view to a run already on the bus: 3D aircraft and lever, power "
            "flows, plots, bus health, run control, failure injection and a virtual lever."
        ),
    )
    add_bus_arguments(p, listen_default=None, connect_default=[DEFAULT_ENDPOINT])
    add_server_arguments(p)
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after this many wall-clock seconds (default: until Ctrl-C)",
    )
    p.set_defaults(func=run)


def add_server_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface the web server binds (default 127.0.0.1; 0.0.0.0 = every interface)",
    )
    p.add_argument("--port", type=int, default=8080, help="web server port (default 8080)")
    p.add_argument(
        "--rate", type=float, default=25.0, metavar="HZ", help="view update rate (default 25 Hz)"
    )
    p.add_argument(
        "--scene-rate",
        type=float,
        default=None,
        metavar="HZ",
        help="the 3D scene's own update rate while a tab draws it in full (default: the view "
        "rate); 8 Hz at most while every tab draws it light (no GPU)",
    )
    p.add_argument(
        "--panel-rate",
        type=float,
        default=None,
        metavar="HZ",
        help="the figures' panels' update rate (default 10 Hz; the plots go at the view rate)",
    )


def check_server_arguments(args: argparse.Namespace) -> None:
    if not 0 < args.port < 65536:
        raise UserError(f"--port {args.port}: must be in 1..65535")
    if not 1.0 <= args.rate <= 120.0:
        raise UserError(f"--rate {args.rate}: must be in [1, 120] Hz")
    if args.scene_rate is not None and not 0.5 <= args.scene_rate <= args.rate:
        raise UserError(f"--scene-rate {args.scene_rate}: must be in [0.5, --rate] Hz")
    if args.panel_rate is not None and not 0.5 <= args.panel_rate <= args.rate:
        raise UserError(f"--panel-rate {args.panel_rate}: must be in [0.5, --rate] Hz")
    # viser would quietly move to the next free port; the URL the user was given must hold
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((args.host, args.port))
        except OSError as exc:
            raise UserError(
                f"cannot serve the web view on {args.host}:{args.port}: {exc.strerror or exc}"
            ) from None


def wait(duration_s: float | None) -> None:
    """Block until Ctrl-C, SIGTERM or `duration_s`."""
    stop = threading.Event()
    old = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        stop.wait(duration_s)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, old)


def _scenarios() -> tuple[str, ...]:
    try:
        from cosim.host.scenario import builtin_names

        names = builtin_names()
    except Exception:  # the list is a convenience; the view works without it
        names = []
    names = sorted(set(names) | {"default"}, key=lambda n: (n != "default", n))
    return tuple(names)


def run(args: argparse.Namespace) -> int:
    from cosim.bus import config_from_namespace
    from web.app import WebApp
    from web.live import LiveLink
    from web.view import View

    check_server_arguments(args)
    cfg = config_from_namespace(args)
    view = View()
    link = LiveLink(cfg, view)
    try:
        try:
            app = WebApp(
                view,
                host=args.host,
                port=args.port,
                controls=link.controls(_scenarios()),
                rate_Hz=args.rate,
                scene_rate_Hz=args.scene_rate,
                panel_rate_Hz=args.panel_rate,
                title=f"flightdeck-cosim: run {cfg.run}",
            )
        except OSError as exc:
            raise UserError(
                f"cannot serve the web view on {args.host}:{args.port}: {exc}"
            ) from None
        app.start()
        print(f"cosim web: view of run {cfg.run!r} at {app.url}", flush=True)
        stop = threading.Event()
        ticker = threading.Thread(target=_sync, args=(link, stop), daemon=True)
        ticker.start()
        wait(args.duration)
        stop.set()
        app.stop()
    finally:
        link.close()
    print("cosim web: stopped", file=sys.stderr)
    return 0


def _sync(link: object, stop: threading.Event) -> None:
    while not stop.wait(1.0):
        link.sync_stats()  # type: ignore[attr-defined]
