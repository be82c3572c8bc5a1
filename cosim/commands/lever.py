"""`cosim lever`: the lever controller (cue logic + device) as its own process on the bus."""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
import time

from cosim import bus as busmod
from cosim.contracts.errors import UserError
from cosim.contracts.messages import LeverPresence
from cosim.contracts.spec import LeverControllerSpec, decode_spec


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "lever",
        help="run the lever controller (cue logic + device) as a process on the Zenoh bus",
        description=(
            "Run the lever controller on the bus: it answers the host's lockstep requests, or "
            "runs paced by the wall clock (real time). With --device sim it also is the "
            "simulated lever device of docs/lever-protocol.md; with --device external it runs "
            "the cue logic only and sends scenes to a device on the bus. By default it connects "
            f"to the host at {busmod.DEFAULT_ENDPOINT} and stays on loopback (docs/bus.md). "
            "Stop it with Ctrl-C or SIGTERM."
        ),
    )
    busmod.add_bus_arguments(p, listen_default=None, connect_default=[busmod.DEFAULT_ENDPOINT])
    p.add_argument(
        "--mode",
        choices=("lockstep", "realtime"),
        default="lockstep",
        help="lockstep: one step a host request (default); realtime: paced by the wall clock",
    )
    p.add_argument(
        "--device",
        choices=("sim", "external"),
        default="sim",
        help="sim: the simulated lever in this process (default); external: a device on the bus",
    )
    p.add_argument(
        "--spec",
        default=None,
        metavar="JSON",
        help=(
            "the lever controller's spec as JSON (what `cosim run` sends: hand, seed, "
            "position0_m, exchange_ticks, cue_params, lever_map); instead of the four below"
        ),
    )
    p.add_argument("--hand", default=None, help="hand model of the simulated lever (default a)")
    p.add_argument("--seed", type=int, default=None, help="seed of the simulated lever (default 0)")
    p.add_argument(
        "--position0",
        type=float,
        default=None,
        metavar="M",
        help="initial lever position of the simulated lever, m (the scenario's; default 0)",
    )
    p.add_argument(
        "--exchange-ticks",
        type=int,
        default=None,
        metavar="N",
        help="10 kHz ticks an exchange step (the scenario's; default 100 = 100 Hz)",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="real time: pace at this multiple of the wall clock (default 1)",
    )
    p.add_argument(
        "--no-rt",
        action="store_true",
        help="real time: do not ask for the real-time scheduling class (SCHED_RR)",
    )
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    p.add_argument(
        "--json", action="store_true", help="print the node's statistics as JSON at exit"
    )
    p.set_defaults(func=run)


LOOK_EVERY_S = 0.05
"""How often the look for a second controller asks (`_refuse_a_second_controller`)."""


def _refuse_a_second_controller(
    bus: busmod.Bus,
    host_wait_s: float = 1.0,
    look_s: float = 1.0,
    ready: threading.Event | None = None,
    cancel: threading.Event | None = None,
) -> None:
    """One scene sender a run: stop here if another lever controller holds alive/lever.

    Waits up to `host_wait_s` for the host's token first (the link to the host is up then),
    and asks the host whether it sees `alive/lever` held (host/lever_held: the host is linked
    to every controller of its run); a host token that comes later, while the look lasts, is
    asked then (under load a new session's link to its host took longer than 1 s). Then it
    asks the bus itself for `look_s`, and on until `ready` is set (this process's start-up,
    which the look overlaps: `_Look`): peers do not forward for each other, so the other
    controller's token answers only once gossip has linked this session to it directly (one
    query right after the host's token missed it in CI; a 1 s look missed it at load 15). A
    controller started before its host is not seen here, and the host reports a second scene
    sender on lever/scene instead. `cancel` ends the look at once, finding nothing (the
    start-up failed)."""
    watch = bus.watch("host")
    deadline = time.monotonic() + look_s

    def looking() -> bool:
        if cancel is not None and cancel.is_set():
            return False
        return time.monotonic() < deadline or (ready is not None and not ready.is_set())

    def host_says_held() -> bool:
        # every controller of the run links to its host, so its answer does not wait for
        # gossip to link this session to the other controller (a 1 s look missed that)
        return any(a.held for a in bus.query(bus.keys.lever_held, LeverPresence, timeout_s=1.0))

    try:
        asked = watch.wait_alive(host_wait_s)
        held = asked and host_says_held()
        held = held or (looking() and bus.present("lever", timeout_s=0.25))
        while not held and looking():
            # polling interval: with no token on the key a query returns at once (~9,500 a
            # second with a host on the bus); spinning so, the look takes the GIL from the
            # warm-up beside it at every switch (a second of Python beside it took 1.3 s)
            time.sleep(LOOK_EVERY_S)
            if not asked and watch.alive():  # the host's token came late (a loaded machine)
                asked = True
                held = host_says_held()
            held = held or bus.present("lever", timeout_s=0.25)
    finally:
        watch.undeclare()
    if held and not (cancel is not None and cancel.is_set()):
        raise UserError(
            f"another lever controller is on run {bus.cfg.run!r} ({bus.keys.alive('lever')} "
            "is held): one scene sender a run. `cosim run` starts its own (`cosim run --lever "
            "external` for a real lever): stop the other one, or give this one another --run (one "
            "that has just died holds the token until its lease runs out: try again then)"
        )


def spec_from_args(args: argparse.Namespace) -> LeverControllerSpec:
    """--spec, or a spec from --hand, --seed, --position0, --exchange-ticks (not both)."""
    single = {
        "hand": args.hand,
        "seed": args.seed,
        "position0_m": args.position0,
        "exchange_ticks": args.exchange_ticks,
    }
    given = {k: v for k, v in single.items() if v is not None}
    if args.spec is not None:
        if given:
            raise UserError(
                "--spec holds the hand, seed, initial position and exchange ticks: "
                "give either --spec or those options"
            )
        return decode_spec(args.spec)
    return LeverControllerSpec(**given)


class _Look:
    """The look for a second controller (`_refuse_a_second_controller`) on a thread of its own
    while this process warms its kernel up (`lever.node.warm_up`): the look waits on the bus
    (queries for at least a second), the warm-up computes (the kernel loaded from numba's
    cache), so the two overlap instead of adding up. The look lasts until the warm-up is done,
    so a machine slow to start this process also gives the other token longer to answer."""

    def __init__(self, bus: busmod.Bus) -> None:
        self.ready = threading.Event()
        self.cancel = threading.Event()
        self.error: BaseException | None = None
        self._thread = threading.Thread(
            target=self._look, args=(bus,), name="second-controller look", daemon=True
        )
        self._thread.start()

    def _look(self, bus: busmod.Bus) -> None:
        try:
            _refuse_a_second_controller(bus, ready=self.ready, cancel=self.cancel)
        except BaseException as exc:  # raised again on the command's thread (`result`)
            self.error = exc

    def result(self) -> None:
        """Once the start-up is done: wait for the look's end, raise what it found."""
        self.ready.set()
        self._thread.join()
        if self.error is not None:
            raise self.error

    def abandon(self) -> None:
        """The start-up failed: end the look (its queries in flight still run out: up to about
        2 s) and wait for its thread, so that it never queries a closed session nor outlives
        the interpreter inside Zenoh (a daemon thread
        still in a query at exit aborted the process with "FATAL: exception not rethrown",
        hiding the start-up's own message: CI run of c29e9e5). What the look found, if it
        found anything before it was told, is dropped: the start-up's failure is the report."""
        self.cancel.set()
        self.ready.set()
        self._thread.join()
        self.error = None


def run(args: argparse.Namespace) -> int:
    # imported when the command runs, not when `cosim` builds its parser (numba, the kernel)
    from lever.node import LeverNode, NodeParams, warm_up

    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration {args.duration}: must be > 0 seconds")
    logging.basicConfig(level=logging.WARNING, format="cosim lever: %(message)s")
    params = NodeParams(
        mode=args.mode,
        device=args.device,
        spec=spec_from_args(args),
        speed=args.speed,
        rt_priority=not args.no_rt,
    )
    cfg = busmod.config_from_namespace(args)
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        with busmod.open_bus(cfg) as bus:
            look = _Look(bus)
            try:
                warm_up(params)  # while the look waits on the bus
            except BaseException:
                look.abandon()
                raise
            look.result()
            node = LeverNode(bus, params)
            print(
                f"cosim lever: {params.mode}, device {params.device}, run {cfg.run}, "
                f"connect {list(cfg.connect) or '-'}, listen {list(cfg.listen) or 'loopback'}",
                file=sys.stderr,
                flush=True,
            )
            stats = node.run(stop, args.duration)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if args.json:
        print(json.dumps(stats))
    return 0
