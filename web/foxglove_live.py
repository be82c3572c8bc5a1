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

PARTS: tuple[tuple[str, str, type], ...] = (
    ("aircraft", "aircraft", AircraftState),
    ("powertrain", "powertrain", PowertrainState),
    ("state", "state", LeverState),
    ("scene", "scene", HapticScene),
    ("intent", "intent", LeverIntent),
)
"""(the ObserverFrame field, the bus key's name in `Keys`, its type) of each part streamed."""

READ_S = 0.02
"""How often the bridge reads the bus (a pass takes what came since the last one)."""


class FoxgloveBridge:
    """The host's frames and events of run `cfg.run` on a Foxglove WebSocket server at
    `host:port`. `start()` begins reading; `close()` stops the server and the bus session.
    `logged` counts the messages put on each topic."""

    def __init__(self, cfg: BusConfig, host: str = "127.0.0.1", port: int = 8765) -> None:
        self.bus: Bus = open_bus(cfg)
        self.keys = self.bus.keys
        self._ctx = foxglove.Context()
        try:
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
        self._channels: dict[str, foxglove.Channel] = {}
        # every topic advertised from the start: a client subscribes to what it was shown
        for _, name, kind in PARTS:
            self._channel(getattr(self.keys, name), kind)
        self._channel(self.keys.events, Event)
        self._last: dict[str, tuple[int, float]] = {}
        self.logged: dict[str, int] = {}
        self.run_number: int | None = None
        self.sessions = 0
        """Sessions cleared for a new run."""
        self._frames = self.bus.poller(self.keys.observer, ObserverFrame, 4096)
        self._events = self.bus.poller(self.keys.events, Event, 4096)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="foxglove", daemon=True)

    @property
    def url(self) -> str:
        return f"ws://127.0.0.1:{self.server.port}"

    def start(self) -> FoxgloveBridge:
        self._thread.start()
        return self

    def _channel(self, key: str, kind: type) -> foxglove.Channel:
        ch = self._channels.get(key)
        if ch is None:
            schema = foxglove.Schema(
                name=kind.__name__,
                encoding="jsonschema",
                data=msgspec.json.encode(msgspec.json.schema(kind)),
            )
            ch = foxglove.Channel(key, schema=schema, message_encoding="json", context=self._ctx)
            self._channels[key] = ch
        return ch

    def _log(self, key: str, msg: msgspec.Struct, t_s: float) -> None:
        self._channel(key, type(msg)).log(msgspec.json.encode(msg), log_time=int(t_s * 1e9))
        self.logged[key] = self.logged.get(key, 0) + 1

    def on_frame(self, frame: ObserverFrame) -> None:
        if frame.run != self.run_number:
            if self.run_number is not None:  # a new run: its time starts again
                self.server.clear_session()
                self.sessions += 1
                self._last.clear()
            self.run_number = frame.run
        for field, name, _ in PARTS:
            part = getattr(frame, field)
            if part is None:
                continue
            key = getattr(self.keys, name)
            stamp = (part.seq, part.t_s)
            if self._last.get(key) == stamp:
                continue  # a part the frames repeat
            self._last[key] = stamp
            self._log(key, part, frame.t_s)
        self.server.broadcast_time(int(frame.t_s * 1e9))

    def on_event(self, ev: Event) -> None:
        self._log(self.keys.events, ev, ev.t_s)

    def read(self) -> None:
        """One pass: the events and frames that came since the last (invalid ones are counted
        by the bus and skipped)."""
        self._events.drain(self.on_event, 4096)
        self._frames.drain(self.on_frame, 4096)

    def _loop(self) -> None:
        while not self._stop.wait(READ_S):
            self.read()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(5.0)
        self.server.stop()
        self.bus.close()

    def stats(self) -> dict[str, Any]:
        return {"url": self.url, "logged": dict(self.logged), "sessions": self.sessions}


def serve(
    cfg: BusConfig, host: str, port: int, wait: Callable[[], None], say: Callable[[str], None]
) -> dict[str, Any]:
    """Serve run `cfg.run` on Foxglove until `wait()` returns; its stats."""
    bridge = FoxgloveBridge(cfg, host, port).start()
    try:
        say(
            f"cosim foxglove: run {cfg.run!r} on {bridge.url} (Foxglove: Open connection > "
            "Foxglove WebSocket; layout docs/foxglove-layout.json)"
        )
        wait()
    finally:
        bridge.close()
    return bridge.stats()
