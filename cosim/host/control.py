"""The host's side of the bus in lockstep and real time: the bus opened on a loopback port,
`cosim lever` (and `cosim web`) started and waited for, and the run control the web view
drives (Commands on cmd/*, its virtual lever's intents on lever/intent)."""

from __future__ import annotations

import contextlib
import logging
import socket
import subprocess
import threading
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import msgspec

from cosim.bus import DEFAULT_PORT, Bus, BusConfig, open_bus
from cosim.contracts.errors import UserError
from cosim.contracts.keys import COMMANDS, relative
from cosim.contracts.messages import (
    AircraftState,
    Command,
    Event,
    LeverIntent,
    ObserverFrame,
)
from cosim.contracts.spec import LeverControllerSpec, encode_spec
from cosim.host import processes
from cosim.host.links import LockstepLink, RealtimeLink
from cosim.host.observer_frames import FrameSchedule
from cosim.host.processes import BusOptions
from cosim.host.seq_streams import SeqStreams
from cosim.host.summary import AIRCRAFT_HZ

log = logging.getLogger("cosim.host")

LEVER_UP_S = 60.0
"""How long the host waits for its lever controller (a cold start compiles the kernel)."""
LEVER_READY_S = 10.0
"""Real time with the simulated lever: how long the host then waits for the first state it
would fly (`RealtimeLink.wait_ready`) before it starts the run's clock anyway (the fail-safe
flies until the lever answers, as on any loss)."""


def open_host_bus(run_id: str, mode: str, opts: BusOptions) -> tuple[Bus, str]:
    """The host's bus and its endpoint. Real time listens on the well-known port when it is
    free, so that `cosim web` or a real lever started by hand finds the run; otherwise (a
    second run) any free port."""
    realtime_free = mode == "realtime" and processes.port_free(DEFAULT_PORT)
    port = DEFAULT_PORT if realtime_free else processes.free_port()
    endpoint = opts.listen or f"tcp/127.0.0.1:{port}"

    def config(endpoint: str) -> BusConfig:
        return BusConfig(
            run=run_id,
            listen=(endpoint,),
            connect=opts.connect,
            lease_ms=opts.lease_ms,
            config_file=opts.config_file,
        )

    try:
        return open_bus(config(endpoint)), endpoint
    except UserError:
        if opts.listen or not realtime_free:
            raise
        # the well-known port was taken between the look and the bind (another run started
        # at the same moment): any free port (measured: two real-time tests at once on the
        # xdist workers, one of them failed "Address already in use" on 7447)
        endpoint = f"tcp/127.0.0.1:{processes.free_port()}"
        return open_bus(config(endpoint)), endpoint
    except Exception as exc:  # taken in the meantime: any free port
        if opts.listen:
            raise UserError(f"--listen {opts.listen}: cannot listen there ({exc})") from None
        endpoint = f"tcp/127.0.0.1:{processes.free_port()}"
        return open_bus(config(endpoint)), endpoint


def child_bus_args(opts: BusOptions) -> list[str]:
    """The host's Zenoh config file for a child (`cosim lever`, `cosim web`): its TLS and access
    control reach every process of the run (issue 15: the lever of a TLS run never came up)."""
    return ["--config", opts.config_file] if opts.config_file else []


def lever_command(
    mode: str, endpoint: str, run_id: str, spec: LeverControllerSpec, speed: float,
    lease_ms: int | None, external: bool, opts: BusOptions | None = None,
) -> list[str]:  # fmt: skip
    """`cosim lever` for this run: the spec the host would build in-process, its pace and lease,
    the host's Zenoh config file; with an external pilot (a real lever on the bus) the cue logic
    only. `--json`: it prints its statistics (its rejections by reason) when it stops."""
    cmd = ["lever", "--mode", mode, "--connect", endpoint, "--run", run_id, "--json"]
    cmd += child_bus_args(opts or BusOptions())
    cmd += ["--spec", encode_spec(spec)]
    if mode == "realtime" and speed != 1.0:
        cmd += ["--speed", repr(speed)]
    if lease_ms is not None:
        cmd += ["--lease", str(lease_ms)]
    if external:
        cmd += ["--device", "external"]
    return cmd


FOXGLOVE_UP_S = 30.0
"""How long `cosim foxglove` may take to listen (a Python process that opens a Zenoh session and
the SDK's server: ~1-2 s here)."""


def _start_foxglove(
    opts: BusOptions, endpoint: str, run_id: str, web_port: int | None, procs: list, quiet: bool
) -> subprocess.Popen | None:
    """`cosim foxglove` on the run's bus, among the run's children (`cosim run --foxglove`)."""
    port = opts.foxglove_port
    if port is None:
        return None
    if port == web_port:
        raise UserError(f"port {port} is the web view's: give another --foxglove")
    if not processes.port_free(port):
        raise UserError(f"port {port} is in use (the bus, a web view?): give another --foxglove")
    cmd = ["foxglove", "--connect", endpoint, "--run", run_id, "--port", str(port)]
    procs.append(processes.spawn(cmd + child_bus_args(opts), "the Foxglove server", quiet))
    return procs[-1]


def wait_for_foxglove(proc: subprocess.Popen, port: int) -> str:
    """Until `cosim foxglove` listens (its bus readers are declared by then); its URL. A
    UserError, with its last line, if it exits first."""
    deadline = time.monotonic() + FOXGLOVE_UP_S
    while True:
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.5):
            return f"ws://127.0.0.1:{port}"
        if proc.poll() is not None:
            why = processes.last_error_line(proc) or f"exit code {proc.returncode}"
            raise UserError(f"the Foxglove server (cosim foxglove) did not start: {why}")
        if time.monotonic() > deadline:
            raise UserError(
                f"the Foxglove server (cosim foxglove) did not listen on port {port} in "
                f"{FOXGLOVE_UP_S:g} s"
            )
        time.sleep(0.05)  # polling interval: until it listens


def wait_for_lever(
    link: LockstepLink | RealtimeLink, proc: subprocess.Popen, endpoint: str
) -> None:
    """Until the lever controller's liveliness token shows; a UserError if it exits first."""
    deadline = time.monotonic() + LEVER_UP_S
    while not link.wait_for_lever(0.25):
        if proc.poll() is not None:
            err = processes.last_error_line(proc)
            raise UserError(
                f"the lever controller did not come up on {endpoint}" + (f": {err}" if err else "")
            )
        if time.monotonic() > deadline:
            # the process still runs: say how long it was given (a fresh checkout's first
            # start compiles the lever's kernel, ~17 s on an idle machine)
            raise UserError(
                f"the lever controller did not come up on {endpoint} within {LEVER_UP_S:g} s "
                "(its liveliness token never showed; a first start compiles the lever's kernel)"
            )


@dataclass
class BusRun:
    """What a bus-mode run opened: the bus, the lever link, the children, what to announce."""

    bus: Bus
    link: LockstepLink | RealtimeLink
    control: RunControl
    info: dict[str, Any] = field(default_factory=dict)


def start(
    mode: str,
    run_id: str,
    spec: LeverControllerSpec,
    speed: float,
    external: bool,
    opts: BusOptions,
    web_port: int | None,
    procs: list[subprocess.Popen],
    quiet: bool,
    web_lever: bool = False,
) -> BusRun:
    """Open the bus, start `cosim lever` (and `cosim web` when `web_port` is given) and wait for
    the lever; the children go into `procs` (the caller stops them)."""
    bus, endpoint = open_host_bus(run_id, mode, opts)
    link: LockstepLink | RealtimeLink | None = None
    try:
        link = (
            LockstepLink(bus, publish_powertrain=True)
            if mode == "lockstep"
            else RealtimeLink(bus, publish_powertrain=True)
        )
        info: dict[str, Any] = {"bus_endpoint": endpoint, "run": run_id}
        cmd = lever_command(mode, endpoint, run_id, spec, speed, opts.lease_ms, external, opts)
        procs.append(processes.spawn(cmd, "the lever controller (cosim lever)", quiet, True))
        lever_proc = procs[-1]
        info["lever_pid"] = lever_proc.pid
        if web_port is not None:
            if not processes.port_free(web_port):
                raise UserError(
                    f"port {web_port} is in use (another web view?): give --web-port or --no-web"
                )
            web_cmd = ["web", "--connect", endpoint, "--run", run_id, "--port", str(web_port)]
            web_cmd += child_bus_args(opts)
            procs.append(processes.spawn(web_cmd, "the web view (cosim web)", quiet))
            info["web_url"] = f"http://127.0.0.1:{web_port}"
            info["web_pid"] = procs[-1].pid
        fox = _start_foxglove(opts, endpoint, run_id, web_port, procs, quiet)
        wait_for_lever(link, lever_proc, endpoint)
        if fox is not None:
            info["foxglove_url"] = wait_for_foxglove(fox, opts.foxglove_port or 0)
        if isinstance(link, RealtimeLink) and not external:
            # the run's clock starts once the lever's state would be flown (a real device
            # connects when its user starts it: until then its run flies the fail-safe)
            why = link.wait_ready(LEVER_READY_S)
            if why:
                log.warning("the run starts on the fail-safe: %s after %g s", why, LEVER_READY_S)
        return BusRun(bus, link, RunControl(bus, web_lever), info)
    except BaseException:
        try:
            if link is not None:
                link.close()
        finally:
            bus.close()
        raise


OUTSIDE_INTENT_S = 1.0
"""How long another session's intent is shown as an external pilot's (`RunControl.observe`)."""


class RunControl:
    """The host's bus I/O beyond the lever link: host/aircraft, host/events and the observers'
    frames (host/observer: `new_run`, `observe`, `flush`; cosim.host.observer_frames) out, the
    web view's Commands (cmd/*) and its virtual lever's intents (lever/intent, from others) in.

    Who may steer (issue 15): a command of a name the host does not know (keys.COMMANDS), or
    whose name differs from its key's, is refused; every cmd/<name> and the web's intents
    accept one source at a time (cosim.host.seq_streams.SeqStreams.admit); web intents count
    only when the run enables the virtual lever (`web_lever`: the `fly` scenario or
    `cosim run --web-lever`). Every refusal is counted by reason under its key (the unknown
    names under cmd/*) and its first occurrence a kind and key is an Event (`pop_events`).
    """

    QUEUE = 256

    def __init__(self, bus: Bus, web_lever: bool = False) -> None:
        k = bus.keys
        self.bus = bus
        self.web_lever = web_lever
        # for observers only (the view): not express, batched with the host's next messages
        self.aircraft = bus.publisher(k.aircraft, AircraftState, observers_only=True, express=False)
        self.events = bus.publisher(k.events, Event, reliable=True)
        # the run's streams in one, decimated, for observers (cosim.host.observer_frames)
        self.observer = bus.publisher(k.observer, ObserverFrame, observers_only=True, express=False)
        self._frames = FrameSchedule(AIRCRAFT_HZ)
        self.external_pilot = False
        self.outside_intent: tuple[LeverIntent, float] | None = None
        """The newest intent of another session's that is not the web's, and when it came (an
        external pilot's stand-in hand: a test's, `cosim check-lever`'s): refused, and shown in
        the frames while the pilot is external and it is fresh (`OUTSIDE_INTENT_S`)."""
        self._reads_at = -1e18
        self._lock = threading.Lock()
        self._cmd_q: deque[Command] = deque()
        self._gates: dict[str, SeqStreams] = {}
        self._noted: set[tuple[str, str]] = set()
        self._news: list[Event] = []
        self._cmds = bus.on_message(k.cmd_all, Command, self._on_command, stats_key=self._stats_key)
        self._web_new: LeverIntent | None = None
        self._intent_gate = SeqStreams()
        self._intents = bus.on_message(
            k.intent,
            LeverIntent,
            self._on_intent,
            remote_only=True,
        )

    def new_run(self, run: int, t_s: float, *parts: Any, external: bool = False) -> None:
        """Run `run` starts (its `start` event was put): the schedule afresh and its first
        frame (`parts` as `observe`'s). `external`: its pilot is external (a real lever's
        hand, or a device's stand-in hand that another session moves on lever/intent)."""
        self.external_pilot = external
        self.outside_intent = None
        self._frames.reset(run)
        self.observe(t_s, *parts)

    def observe(self, t_s: float, *parts: Any, idle: bool = False) -> None:
        """An exchange step's parts (aircraft, powertrain, intent, lever state, scene: as
        `FrameSchedule.offer`'s): the frames due put on host/observer while anyone reads it
        (`idle`: the loop does not step, a frame now and then). While no one reads, none is
        made, and the schedule starts afresh with the next reader."""
        if not self.observer.matched:
            self._frames.reset()
            return
        aircraft, powertrain, intent, state, scene = parts
        now = time.monotonic()
        outside = self.outside_intent
        if intent is None and self.external_pilot and outside is not None:
            # the newest intent another session put for the device's stand-in hand, while fresh
            intent = outside[0] if now - outside[1] < OUTSIDE_INTENT_S else None
        reads: tuple[tuple[str, int, int], ...] = ()
        if now - self._reads_at >= 1.0:
            reads = self._reads()
        sched = self._frames
        args = (t_s, aircraft, powertrain, intent, state, scene, reads)
        frames = sched.idle(*args) if idle else sched.offer(*args)
        if reads and frames:
            self._reads_at = now  # put: the next in a second
        elif now - self._reads_at >= 1.0 and not reads:
            self._reads_at = now - 0.8  # nothing read yet: look again in 0.2 s
        for frame in frames:
            self.observer.put(frame)

    def _reads(self) -> tuple[tuple[str, int, int], ...]:
        """(key, received, rejected) of the lever's keys this host read (lockstep: its
        replies; real time: the states and scenes), and the intents, from the bus's counters
        (read without adding a key to them: the run's summary lists the keys it read)."""
        k = self.bus.keys
        counts = self.bus.stats.snapshot()["keys"]
        return tuple(
            (relative(key), counts[key]["received"], counts[key]["rejected"])
            for key in (k.state, k.scene, k.reply, k.intent)
            if key in counts and counts[key]["received"]
        )

    def flush(self) -> None:
        """The last step's frame, if it was not put (before an event: its state goes first),
        with the host's reads as they are now (the mission's end: its final counts)."""
        if self.observer.matched:
            for frame in self._frames.flush():
                self.observer.put(msgspec.structs.replace(frame, host_reads=self._reads()))

    def _stats_key(self, key: str) -> str:
        name = key.rsplit("/", 1)[-1]
        return key if name in COMMANDS else self.bus.keys.cmd_all

    def _refuse(self, key: str, why: str, kind: str) -> None:
        self.bus.stats.refused(key, why)
        with self._lock:
            if (kind, key) in self._noted or len(self._noted) > 64:
                return
            self._noted.add((kind, key))
            self._news.append(Event(t_s=0.0, kind=kind, detail=f"{key}: {why} (ignored)"))

    def _on_command(self, msg: Command, key: str) -> None:
        name = key.rsplit("/", 1)[-1]
        if name not in COMMANDS:
            self._refuse(self.bus.keys.cmd_all, "unknown command name", "command_refused")
            return
        if msg.name != name:
            self._refuse(key, "command name differs from its key", "command_refused")
            return
        gate = self._gates.setdefault(key, SeqStreams())
        why = gate.admit(msg.seq)
        if why:
            self._refuse(key, why, "second_command_source")
            return
        with self._lock:
            if len(self._cmd_q) >= self.QUEUE:
                full = True
            else:
                full = False
                self._cmd_q.append(msg)
        if full:
            self.bus.stats.refused(key, "reader queue full (dropped)")

    def _on_intent(self, msg: LeverIntent, key: str) -> None:
        if msg.source != "web":
            self.outside_intent = (msg, time.monotonic())
            self._refuse(
                key, f"intent source {msg.source[:20]!r} is not the web's", "intent_refused"
            )
        elif not self.web_lever:
            self._refuse(key, "the virtual lever is not enabled by this run", "intent_refused")
        else:
            why = self._intent_gate.admit(msg.seq, msg.source)
            if why:
                self._refuse(key, why, "second_intent_source")
            else:
                self._web_new = msg

    def commands(self) -> Iterator[Command]:
        """The Commands that arrived since the last call, in order (never blocks)."""
        while True:
            with self._lock:
                if not self._cmd_q:
                    return
                c = self._cmd_q.popleft()
            yield c

    def pop_events(self) -> list[Event]:
        """Refusal events since the last call (the host stamps them with its time)."""
        with self._lock:
            out, self._news = self._news, []
        return out

    def command_key(self, name: str) -> str:
        return self.bus.keys.cmd(name)

    def web_intent(self) -> LeverIntent | None:
        """The newest intent of the web view's virtual lever since the last call, or None."""
        msg, self._web_new = self._web_new, None
        return msg
