"""`cosim run [SCENARIO]`: fly a mission (the built-in default one with no file).

Real time with the browser view is the default (the README's `./run`); `--mode in-process`
is the fastest batch run, `--mode lockstep` runs the lever controller in its own process and
gives the same results as in-process. Every run is recorded (MCAP) unless `--no-record`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import sys
import time
from pathlib import Path
from typing import Any

from cosim.contracts.errors import UserError
from cosim.host.shutdown import Shutdown


def register(sub: argparse._SubParsersAction) -> None:
    from cosim.host.scenario import builtin_names

    p = sub.add_parser(
        "run",
        help="fly a mission scenario (default: the built-in mission, real time, web view)",
        description=(
            "Fly a mission scenario: the aircraft (JSBSim), the powertrain and the haptic lever. "
            f"SCENARIO is a TOML file or a built-in name ({', '.join(builtin_names())}); none = "
            "the built-in default mission. Fields: docs/scenarios.md. With a real lever "
            "(docs/lever-protocol.md): `cosim run --lever external` (or the `external` "
            "scenario) starts the host and the cue logic; the device connects to the host's "
            "endpoint. Start nothing else on the run: one device and one scene sender a run."
        ),
    )
    p.add_argument("scenario", nargs="?", default=None, metavar="SCENARIO")
    p.add_argument(
        "--mode",
        choices=["in-process", "lockstep", "realtime"],
        default="realtime",
        help="in-process (fastest, no bus), lockstep (lever in its own process, exact), "
        "realtime (paced by the wall clock; default)",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="real-time speed factor (realtime mode): 10 = ten times faster than real time",
    )
    _add_lever_options(p)
    _add_view_options(p)
    p.add_argument(
        "--linger",
        type=float,
        metavar="S",
        help="keep the browser view up S seconds after the mission ends, with its summary "
        "(default: until Ctrl-C when its output goes to a terminal and --json is not given, else 0)",
    )
    p.add_argument(
        "--record", metavar="PATH", help="MCAP recording (default: runs/<name>-<time>.mcap)"
    )
    p.add_argument("--no-record", action="store_true", help="do not record")
    p.add_argument("--max-time", type=float, metavar="S", help="stop after S simulated seconds")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument(
        "--listen",
        metavar="ENDPOINT",
        help="the host's Zenoh endpoint in lockstep/realtime (default tcp/127.0.0.1:7447 when "
        "free, else any free loopback port); a lever device or `cosim web` connects there",
    )
    p.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        default=None,
        help="a Zenoh endpoint the host connects to (repeatable): another machine's peer or a "
        "router (`python -m cosim.bus`), for a lever or a view on another machine",
    )
    p.add_argument(
        "--lease",
        type=int,
        metavar="MS",
        default=None,
        help="Zenoh link lease in ms for the host and its lever controller (default 500): a "
        "hung peer is dropped after this long",
    )
    p.add_argument(
        "--config",
        metavar="FILE",
        default=None,
        help="a Zenoh JSON5 config file as the host's base (e.g. docs/zenoh-lab.json5); the "
        "options above still apply; the environment variable COSIM_ZENOH_CONFIG does the same",
    )
    p.set_defaults(func=run)


def _add_view_options(p: argparse.ArgumentParser) -> None:
    """The browser view and the Foxglove stream."""
    p.add_argument("--no-web", action="store_true", help="do not start the browser view")
    p.add_argument("--web-port", type=int, default=8080, help="port of the browser view")
    p.add_argument(
        "--foxglove",
        type=int,
        default=None,
        metavar="PORT",
        help="also stream the run live to Foxglove on ws://127.0.0.1:PORT (`cosim foxglove`; "
        "a bus mode: realtime or lockstep)",
    )


def _add_lever_options(p: argparse.ArgumentParser) -> None:
    """--lever and --run (the real-lever path), --web-lever and --scenario-dir (who may steer
    the run from the bus)."""
    p.add_argument(
        "--web-lever",
        action="store_true",
        help="let the web view's virtual lever take the lever (always on in the `fly` "
        "scenario); without it the view's intents are refused and counted",
    )
    p.add_argument(
        "--scenario-dir",
        metavar="DIR",
        default=None,
        help="a directory whose scenario files the web view's scenario choice (cmd/scenario) "
        "may name; without it only the built-in scenarios",
    )
    p.add_argument(
        "--lever",
        choices=("sim", "external"),
        default=None,
        help="sim: the simulated lever (the scenario's pilot moves it); external: a real lever "
        "device on the bus sets the power (real time only). Default: as the scenario says "
        "(`external` for the external scenario, else sim)",
    )
    p.add_argument(
        "--run",
        default="default",
        metavar="ID",
        help="run id: every key lives under flightdeck/<ID>/ (two runs can share a network); "
        "give the same --run to the device, `cosim web` and `cosim check-lever`",
    )


def _with_lever(scenario: Any, lever: str | None) -> Any:
    """The scenario flown with `--lever`: external makes a real lever's position the demand."""
    if lever is None or (lever == "external") == (scenario.pilot == "external"):
        return scenario
    if lever == "external":
        return dataclasses.replace(scenario, pilot="external")
    raise UserError(
        f"--lever sim: scenario {scenario.source} is flown by a real lever (lever.pilot = "
        "'external'); fly another scenario with the simulated lever"
    )


def recording_name(name: str) -> str:
    """A scenario's name as a file name: data, never a path (issue 15: `../../x`, an absolute
    name or escape codes decided where the recording went)."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._")[:64]
    return safe or "run"


def _check_numbers(args: argparse.Namespace) -> None:
    if not (math.isfinite(args.speed) and 0.01 <= args.speed <= 1000):
        raise UserError(f"--speed {args.speed:g}: must be in [0.01, 1000]")
    if args.max_time is not None and not (math.isfinite(args.max_time) and args.max_time > 0):
        raise UserError(f"--max-time {args.max_time:g}: must be a finite number > 0")
    if not 1 <= args.web_port <= 65535:
        raise UserError(f"--web-port {args.web_port}: must be a port number, 1-65535")
    if args.scenario_dir is not None and not Path(args.scenario_dir).is_dir():
        raise UserError(f"--scenario-dir {args.scenario_dir}: not a directory")
    if args.foxglove is not None:
        from cosim.commands.foxglove import check_port

        if args.mode == "in-process":
            raise UserError("--foxglove: the in-process mode has no bus to stream from")
        if not args.no_web and args.foxglove == args.web_port:
            raise UserError(f"--foxglove {args.foxglove}: the web view's port (--web-port)")
        check_port("127.0.0.1", args.foxglove)


def run(args: argparse.Namespace) -> int:
    from cosim.host import processes
    from cosim.host.mission import MissionInterrupted, run_mission
    from cosim.host.scenario import load_scenario

    scenario = _with_lever(load_scenario(args.scenario), args.lever)  # checked whole first
    if not re.fullmatch(r"[A-Za-z0-9_\-]{1,64}", args.run):
        raise UserError(f"--run {args.run!r}: must be 1-64 of [A-Za-z0-9_-] (a key segment)")
    _check_numbers(args)
    if args.linger is not None and not args.linger >= 0:
        raise UserError(f"--linger {args.linger:g}: must be >= 0")
    record = None
    if not args.no_record:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        record = args.record or str(Path("runs") / f"{recording_name(scenario.name)}-{stamp}.mcap")
    web = not args.no_web and args.mode != "in-process"

    def started(info: dict) -> None:
        if args.json:
            return
        url = info.get("web_url")
        print(
            f"cosim: flying '{scenario.name}' ({args.mode}"
            + (f", x{args.speed:g}" if args.mode == "realtime" else "")
            + ")",
            file=sys.stderr,
        )
        if url:
            print(f"cosim: web view at {url}", file=sys.stderr)
        if info.get("foxglove_url"):
            print(f"cosim: Foxglove at {info['foxglove_url']}", file=sys.stderr)
        if scenario.pilot == "external":
            print(
                f"cosim: waiting for the lever device on {info.get('bus_endpoint')} "
                f"(its token flightdeck/{args.run}/alive/device); until then the power demand "
                "is held at idle",
                file=sys.stderr,
            )
        if record:
            print(f"cosim: recording to {record}", file=sys.stderr)

    def event(ev: Any) -> None:
        if ev.kind == "speed_not_held":  # at once: the run slows down, the lever is kept
            print(f"cosim: --speed not held at t = {ev.t_s:.1f} s: {ev.detail}", file=sys.stderr)

    guard = Shutdown().install()  # SIGINT, SIGTERM, SIGHUP; a second one during cleanup ignored
    try:
        result = run_mission(
            scenario,
            mode=args.mode,
            record=record,
            speed=args.speed,
            web=web,
            web_port=args.web_port,
            max_time_s=args.max_time,
            on_start=started,
            on_event=event,
            run_id=args.run,
            listen=args.listen,
            connect=tuple(args.connect or ()),
            lease_ms=args.lease,
            zenoh_config=args.config,
            foxglove_port=args.foxglove,
            keep_web=web,
            web_lever=args.web_lever,
            scenario_dir=args.scenario_dir,
            shutdown=guard,
        )
    except MissionInterrupted as exc:
        where = exc.result.recording
        print(
            f"cosim: interrupted at t = {exc.result.summary['sim_time_s']:.1f} s"
            + (f"; recording closed: {where}" if where else ""),
            file=sys.stderr,
        )
        if args.json:
            print(json.dumps(exc.result.summary), flush=True)
        return 130
    except OSError as exc:  # the disk full, the recording's directory gone: I/O, exit 1
        guard.exit_code = 1
        raise UserError(
            f"run: {exc.strerror or exc} ({exc.filename or 'the recording'})", 1
        ) from None
    finally:
        guard.finish(process_exits=bool(getattr(args, "process_entry", False)))
    guard.exit_code = 0
    try:
        s = result.summary
        print(json.dumps(s) if args.json else _report(s), flush=True)
        if result.web is not None:  # the view lingers: Ctrl-C ends it (no watchdog then)
            guard.finish(process_exits=False)
        linger = args.linger
        if linger is None:  # by default only for a person at a terminal, never in a script
            linger = (
                math.inf if not args.json and sys.stdout.isatty() and sys.stderr.isatty() else 0
            )
        _linger(result.web, linger, args.web_port)
    finally:
        processes.stop(result.web)  # a broken pipe or a signal while printing: still stopped
    return 0


def _linger(web: Any, linger_s: float, port: int) -> None:
    """Keep the view (with the mission's summary) up after the end, then stop it."""
    from cosim.commands.web import wait
    from cosim.host import processes

    if web is None or web.poll() is not None:
        return
    try:
        if linger_s > 0:
            until = "until Ctrl-C" if math.isinf(linger_s) else f"for {linger_s:g} s"
            print(
                f"cosim: the view stays at http://127.0.0.1:{port} with the mission's summary "
                f"{until}",
                file=sys.stderr,
                flush=True,
            )
            wait(None if math.isinf(linger_s) else linger_s)
    finally:
        processes.stop(web)


def _report(s: dict) -> str:
    lines = [
        f"completed: {s['completed']}  phases: {', '.join(s['phases_reached'])}",
        f"sim time {s['sim_time_s']:.1f} s in {s['wall_time_s']:.1f} s wall",
        f"SoC {s['soc_start']:.3f} -> {s['soc_end']:.3f} (min {s['soc_min']:.3f}), "
        f"fuel used {s['fuel_used_kg']:.2f} kg, energy balance error {s['energy_balance_error_norm']:.2e}",
        "time in flow case (s): "
        + ", ".join(f"{k} {v:.0f}" for k, v in s["time_in_flow_case_s"].items()),
        "time in cue (s): " + ", ".join(f"{k} {v:.0f}" for k, v in s["time_in_cue_s"].items()),
        f"force rms error {s['force_rms_error_N']:.3f} N",
    ]
    bus = s.get("bus", {})
    msgs = bus.get("messages", {})
    if "link" in bus:
        lines.append(
            f"bus: {msgs.get('published', 0)} messages published, {bus.get('rejections', 0)} "
            f"rejected, lever lost {bus.get('peer_losses', 0)} times"
        )
    if s.get("recording"):
        lines.append(f"recording: {s['recording']}")
    return "\n".join(lines)
