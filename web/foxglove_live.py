"""A run streamed live to Foxglove, over its WebSocket protocol (the Foxglove SDK's server).

`cosim foxglove` (or `cosim run --foxglove PORT`) attaches to a run on the bus as the web view
does: it reads the host's frames (host/observer, `ObserverFrame`) and events (host/events),
and serves them on ws://127.0.0.1:8765. In Foxglove: *Open connection > Foxglove WebSocket*,
then *Layouts > Import from file* with docs/foxglove-layout.json: the topics are the
recording's (`flightdeck/<run>/host/powertrain`, `.../lever/state`, ...), with the same JSON
schemas, so the layout that plots a recording plots the live run too.

Each part of a frame (aircraft, powertrain, the lever's state and scene, the intent) goes on
its own topic when it is new (its seq or time changed): the frames repeat a part between its
updates. A message's log time is the frame's simulated time in ns (truncated, as a
recording's), as in a real-time recording, and the server's clock (Foxglove's time) follows
it. A new run (the frames' `run` number changes) clears the session: Foxglove starts its
plots afresh instead of drawing the new run's time, which starts again at 0, over the old one.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

import foxglove
import msgspec

from cosim.bus import Bus, BusConfig, open_bus
from cosim.contracts.messages import (
    AircraftState,
    Event,
    HapticScene,
    LeverIntent,
    LeverState,
    ObserverFrame,
    PowertrainState,
)

PARTS: tuple[tuple[str, type], ...] = (
    ("aircraft", AircraftState),
    ("powertrain", PowertrainState),
    ("state", LeverState),
    ("scene", HapticScene),
    ("intent", LeverIntent),
)
"""(the ObserverFrame field, which is also the bus key's name in `Keys`, its type) of each part
streamed."""

READ_S = 0.02
"""How often the bridge reads the bus (a pass takes what came since the last one)."""

MAX_NS = 2**63
"""Log times Foxglove takes: ns from 0 to this (a u64; a message's time outside, negative or
from after the year 2262, is a valid message that cannot be logged: counted, skipped)."""

log = logging.getLogger(__name__)


def _ns(t_s: float) -> int | None:
    """A simulated time as a log time (ns, truncated as a recording's), or None."""
    t_ns = t_s * 1e9
    return int(t_ns) if 0.0 <= t_ns < MAX_NS else None


class FoxgloveBridge:
    """The host's frames and events of run `cfg.run` on a Foxglove WebSocket server at
    `host:port`. `start()` begins reading; `close()` stops the server and the bus session.
    `logged` counts the messages put on each topic, `skipped` those whose time cannot be a log
    time, `errors` those that failed to go out (each reason logged once a key)."""

    def __init__(self, cfg: BusConfig, host: str = "127.0.0.1", port: int = 8765) -> None:
        self.bus: Bus = open_bus(cfg)
        self.keys = self.bus.keys
        self.url = f"ws://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{port}"
        self._ctx = foxglove.Context()
        self._channels: dict[str, foxglove.Channel] = {}
        self._last: dict[str, tuple[int, float]] = {}
        self.logged: dict[str, int] = {}
        self.skipped: dict[str, int] = {}
        self.errors: dict[str, int] = {}
        self.run_number: int | None = None
        self._frame_seq = -1
        """The last frame's seq: one lower is a new host process's (its publisher's seq starts
        again), the run then new whether or not its start event was read."""
        self.sessions = 0
        """Sessions cleared for a new run."""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="foxglove", daemon=True)
        try:
            # every topic advertised from the start (a client subscribes to what it was
            # shown), and the readers declared before the server listens: who connects once it
            # does misses nothing the host put after that
            kinds = [(getattr(self.keys, name), kind) for name, kind in PARTS]
            for key, kind in [*kinds, (self.keys.events, Event)]:
                self._channels[key] = self._channel(key, kind)
            self._frames = self.bus.poller(self.keys.observer, ObserverFrame, 4096)
            self._events = self.bus.poller(self.keys.events, Event, 4096)
            self.server = foxglove.start_server(
                name=f"flightdeck-cosim: run {cfg.run}",
                host=host,
                port=port,
                capabilities=[foxglove.Capability.Time],
                context=self._ctx,
            )
        except BaseException:
            self.bus.close()
            raise

    def start(self) -> FoxgloveBridge:
        self._thread.start()
        return self

    def _channel(self, key: str, kind: type) -> foxglove.Channel:
        """Topic `key` for messages of `kind`, JSON with its JSON schema (as a recording's)."""
        schema = foxglove.Schema(
            name=kind.__name__,
            encoding="jsonschema",
            data=msgspec.json.encode(msgspec.json.schema(kind)),
        )
        return foxglove.Channel(key, schema=schema, message_encoding="json", context=self._ctx)

    def _log(self, key: str, msg: msgspec.Struct, t_s: float) -> None:
        t_ns = _ns(t_s)
        if t_ns is None:
            self.skipped[key] = self.skipped.get(key, 0) + 1
            return
        self._channels[key].log(msgspec.json.encode(msg), log_time=t_ns)
        self.logged[key] = self.logged.get(key, 0) + 1

    def _new_run(self, run: int, force: bool = False) -> None:
        """A run's start: a new session (Foxglove starts afresh: the run's time starts again).
        `force`: a new host process, whose run number may equal the old one's."""
        if self.run_number is not None and (force or run != self.run_number):
            self.server.clear_session()
            self.sessions += 1
            self._last.clear()
        self.run_number = run

    def on_frame(self, frame: ObserverFrame) -> None:
        new_host = frame.seq < self._frame_seq
        self._frame_seq = frame.seq
        if new_host and self.run_number is not None:
            self._new_run(frame.run, force=True)
        if self.run_number is not None and frame.run < self.run_number:
            return  # an older run's frame, read after the new run's start
        if frame.run != self.run_number:
            self._new_run(frame.run)
        for name, _ in PARTS:
            part = getattr(frame, name)
            if part is None:
                continue
            key = getattr(self.keys, name)
            stamp = (part.seq, part.t_s)
            if self._last.get(key) == stamp:
                continue  # a part the frames repeat
            self._last[key] = stamp
            self._log(key, part, frame.t_s)
        t_ns = _ns(frame.t_s)
        if t_ns is not None:
            self.server.broadcast_time(t_ns)

    def on_event(self, ev: Event) -> None:
        if ev.kind == "start" and 1 <= ev.value < 2**31 and ev.value == int(ev.value):
            self._new_run(int(ev.value))  # its value is the run's number: before its frames
            self._frame_seq = -1  # and its frames may come from a new host process
        self._log(self.keys.events, ev, ev.t_s)

    def _safe(self, handle: Callable[[Any], None], key: str) -> Callable[[Any], None]:
        """`handle`, with what it raises counted and logged (once a key), not raised: one bad
        message stops neither the pass nor the stream."""

        def safe(msg: Any) -> None:
            try:
                handle(msg)
            except Exception as exc:
                n = self.errors[key] = self.errors.get(key, 0) + 1
                if n == 1:
                    log.warning("a message on %s not sent to Foxglove: %s", key, exc)

        return safe

    def read(self) -> None:
        """One pass: the events and frames that came since the last (invalid ones are counted
        by the bus and skipped)."""
        self._events.drain(self._safe(self.on_event, self.keys.events), 4096)
        self._frames.drain(self._safe(self.on_frame, self.keys.observer), 4096)

    def _loop(self) -> None:
        while not self._stop.wait(READ_S):
            self.read()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(5.0)
        try:
            self.server.stop()
        finally:
            self.bus.close()

    def stats(self) -> dict[str, Any]:
        return {
            "url": self.url,
            "logged": dict(self.logged),
            "skipped": dict(self.skipped),
            "errors": dict(self.errors),
            "sessions": self.sessions,
        }
