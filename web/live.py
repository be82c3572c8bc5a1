"""Attach a `View` to a run on the bus: subscribe to its keys, watch who is alive, publish controls.

The only module of `web/` that talks to the bus (through `cosim.bus`). A live view reads two
keys of the run (`LIVE_TOPICS`): the host's events and its frames, host/observer, which carry
the run's streams decimated to ~30 Hz of simulated time (cosim.host.observer_frames): ~300
messages a wall second at x10, where the streams themselves were ~5,300, each of which cost its
publisher and this process Zenoh's per-message work (docs/web.md, "Session 39"). They wait
undecoded in Zenoh's own FIFO of each key (`Bus.poller`), and one thread of this link's,
`web-intake`, decodes what waits every `INTAKE_PERIOD_S` and hands it to `View.feed`. Zenoh's
network thread never runs Python code. A FIFO holds `FIFO` samples (~27 s of frames at x10),
read up to `READ_MAX` a key a pass: a view stalled for up to that holds up no publisher and
loses nothing (tests/web/test_live.py). Beyond it, what Zenoh does was not pinned down: a
stall of two FIFOs' worth of reliable puts passed alone here and failed once under load (cause
not captured), and a probe of 60,000 reliable puts into an unread FIFO of 100 finished with 102
read. The intake thread therefore does nothing but decode and feed, and never stops on a
message the view cannot take (`_take`); a message Zenoh drops is counted as lost, by its
sequence number, in the bus-health panel. Run control
(`cmd/*`: a click now and then, any name) keeps a callback reader.
"""

from __future__ import annotations

import logging
import threading
from functools import partial
from typing import Any

from cosim.bus import READ_MAX, Bus, BusConfig, PollReader, open_bus
from cosim.contracts.keys import EVENTS
from cosim.contracts.messages import Command, LeverIntent
from web.app import Controls
from web.view import LIVE_TOPICS, View

log = logging.getLogger(__name__)

INTAKE_PERIOD_S = 0.02
"""How often `web-intake` reads the FIFOs: the view's frames come at 25 Hz (40 ms), so a
message is in the view at most ~20 ms after it arrived, and the read is one batch a key."""

FIFO = 8192
"""Samples a key's FIFO holds: ~27 s of host/observer at x10 (~300 frames a second; beyond it:
module docstring). A full one costs memory: 8,000 frames waiting took a process from 62 to
131 MB here (~8.6 kB a frame of ~1.4 kB: Zenoh keeps more than the payload). When the view
read the streams, six such FIFOs of a view that fell behind at x20 took `cosim web` to
1.2 GB (`cosim bench --only realtime`, docs/web.md "Session 39")."""

FIRST = (EVENTS,)
"""Read first in each pass: a run's `start` event clears the picture, so the new run's first
frames that came behind it in the same pass are kept. Read last, they were cleared with it, a
whole pass of them, and a pass of a starved view spans more than 20 ms: in a `./test` run the
summary of a x10 mission began 2.8 s late (37.2 s of 40 flown). The old run's frames read
after the `start` (at a reset, in the same pass) are dropped by their run number: the event's
value is the new run's (web/view.py `_frame_locked`)."""


class LiveLink:
    """Subscriptions of one web process to one run, and the publishers behind its controls."""

    def __init__(self, cfg: BusConfig, view: View, bus: Bus | None = None) -> None:
        self.view = view
        self.bus = bus if bus is not None else open_bus(cfg)
        k = self.bus.keys
        names = sorted(LIVE_TOPICS, key=lambda n: n not in FIRST)
        # this view's own virtual-lever intents come back inside the host's frames when they
        # fly (the intent in use); it does not read lever/intent itself
        self._polls: list[tuple[PollReader[Any], str]] = [
            (self.bus.poller(f"{k.prefix}/{name}", LIVE_TOPICS[name], FIFO), f"{k.prefix}/{name}")
            for name in names
        ]
        self._cmds = self.bus.on_message(k.cmd_all, Command, self._on_msg)
        self._watch = self.bus.watch("*", on_change=lambda key, up: view.set_peer(key, up))
        self.bus.token("web")
        self._cmd_pubs: dict[str, object] = {}
        self._intent = self.bus.publisher(k.intent, LeverIntent, reliable=True)
        self._stop = threading.Event()
        self.failed = 0
        """Messages the view could not take (`_take`: each logged up to the third)."""
        self._intake = threading.Thread(target=self._intake_loop, name="web-intake", daemon=True)
        self._intake.start()

    def _intake_loop(self) -> None:
        while not self._stop.wait(INTAKE_PERIOD_S):
            self.read()

    def read(self) -> None:
        """Decode what waits on every key (at most READ_MAX a key) into the view."""
        for reader, key in self._polls:
            reader.drain(partial(self._take, key), READ_MAX)

    def _take(self, key: str, msg: object) -> None:
        """One message into the view. Never raises: a message the view cannot take is logged
        (the first few) and counted in `failed`, and the pass goes on to the next one, on this
        key and the others, as a callback reader did (cosim.bus CallbackReader)."""
        try:
            self.view.feed(key, msg)
        except Exception:  # the view must never stop reading on one bad message
            self.failed += 1
            if self.failed <= 3:
                log.exception("web-intake: a message on %s could not be taken into the view", key)

    def _on_msg(self, msg: object, key: str) -> None:
        self.view.feed(key, msg)

    def command(self, name: str, value: str = "") -> None:
        """Publish Command(name, value) on cmd/<name> (reliable: a click is never dropped)."""
        pub = self._cmd_pubs.get(name)
        if pub is None:
            pub = self._cmd_pubs[name] = self.bus.publisher(
                self.bus.keys.cmd(name), Command, reliable=True
            )
        pub.put(Command(name=name, value=value), t_s=self.view.t_s)  # type: ignore[attr-defined]

    def intent(self, position_m: float) -> None:
        self._intent.put(LeverIntent(position_m=position_m, source="web"), t_s=self.view.t_s)

    def sync_stats(self) -> None:
        """Copy the bus's rejection counters into the view (the bus-health panel shows them)."""
        prefix = self.bus.keys.prefix + "/"
        for key, st in self.bus.stats.snapshot()["keys"].items():
            if st["rejected"] and key.startswith(prefix):
                self.view.set_rejected(key, st["rejected"])

    def controls(self, scenarios: tuple[str, ...] = ("default",)) -> Controls:
        return Controls(command=self.command, intent=self.intent, scenarios=scenarios)

    def close(self) -> None:
        self._stop.set()
        self._intake.join(timeout=2.0)
        if self._intake.is_alive():
            log.warning("web-intake still in a pass after 2 s: the bus is closed under it")
        self.bus.close()
