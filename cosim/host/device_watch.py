"""What the real-time host checks of the lever device it flies (docs/lever-protocol.md, 6a).

`DeviceWatch(bus)` sits beside the host's `RealtimeLink` and judges every lever state before
its position becomes the power demand. A state is flown only while:

  - the device's liveliness token `alive/device` is present (its loss is a lever loss, seen
    within the device's link lease: 500 ms when the device sets it as the protocol says);
  - the device has answered the `lever/info` query with a valid DeviceInfo (asked again every
    `info_retry_s` until it does; before that its states are not flown);
  - the state is of the stream's first source (a second one, told by its own seq sequence,
    is refused by the link's gate until the first has gone; event `second_state_source`);
  - `position_m` is within the stroke of its info +-`POSITION_MARGIN_M` (end-stop compliance).

A state that fails is rejected: counted under lever/state in the bus statistics with the
reason, and the link reports the lever lost, so the host's fail-safe holds the last valid
demand (0.5 s) and then ramps it, as on any loss. Besides, as warnings that do not stop the
flight: the state rate measured over `rate_window_s` against the info's `state_rate_Hz`, on
the device's own clock (the states' `t_s`: a real device's wall clock, or the run's clock that
`cosim lever` follows, so a simulated lever at x10 is 200 Hz, not the 2,000 states a wall
second it sends) (event `device_rate` past +-`rate_tolerance`, `device_rate_ok` when back) and a second scene
sender on `lever/scene` (event `second_scene_sender`: another `cosim lever`, a
`check-lever`). Every finding is an Event for the host to flag, publish and record.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from cosim.bus import Bus
from cosim.contracts.messages import DeviceInfo, Event, HapticScene, LeverState
from cosim.host.seq_streams import SeqStreams

log = logging.getLogger("cosim.device")

POSITION_MARGIN_M = 0.002
"""A position may exceed the stroke by this much (docs/lever-protocol.md, LeverState)."""
_NEWS = frozenset({"device_up", "device_info", "device_rate_ok", "lever_state_ok"})
"""Events that report a recovery or a normal start: logged at INFO, the rest as warnings."""
RATE_TOLERANCE = 0.2
"""The measured state rate may differ from the info's `state_rate_Hz` by this fraction before
the host warns (the checker holds a device to +-10 %; the host allows for a loaded machine)."""


class DeviceWatch:
    """Judges the lever states of one run's device; thread-safe (the link's reads feed it, on
    the exchanging thread or the link's idle reader; its info query runs on a thread of its own)."""

    def __init__(
        self,
        bus: Bus,
        *,
        rate_window_s: float = 1.0,
        rate_tolerance: float = RATE_TOLERANCE,
        info_retry_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.bus = bus
        self.rate_window_s = rate_window_s
        self.rate_tolerance = rate_tolerance
        self.info_retry_s = info_retry_s
        self._clock = clock
        self._lock = threading.Lock()
        self.info: DeviceInfo | None = None
        self.scenes = SeqStreams()
        self.states = SeqStreams()
        self.events: list[Event] = []
        self.rejected = 0
        self.rate_Hz: float | None = None
        self._t_s = 0.0
        self._n_states = 0
        self._window_t0: float | None = None
        """Start of the rate window (wall clock): the first state after the device (re)appeared."""
        self._first_t_s = 0.0
        self._last_t_s = 0.0
        """The window's first and newest state stamps (`t_s`, the device's clock)."""
        self._rate_bad = False
        self._out_of_range = False
        self._second_scene_s = -1e18
        self._second_state_s = -1e18
        self._stop = threading.Event()
        self.token = bus.watch("device", on_change=self._on_token)
        self._thread = threading.Thread(target=self._ask_info, name="device-info", daemon=True)
        self._thread.start()

    # ---------------------------------- fed by Zenoh's thread (tokens) and the link's reads

    def _on_token(self, key: str, alive: bool) -> None:
        with self._lock:
            self._window_t0 = None  # a window across a loss or a restart is no rate
        if alive:
            self._event("device_up", f"{key} declared")
        else:
            self._event("device_token_lost", f"{key} gone: the device is lost")

    def on_state(self, state: LeverState, key: str) -> None:
        """A state of the stream's one source (the link's gate counts every source in
        `states` first and refuses the second one's states: cosim.host.links.RealtimeLink)."""
        with self._lock:
            if self._window_t0 is None or state.t_s < self._last_t_s:
                # the first state, or a stamp gone back (a new run, the device restarted):
                # a window across it is no rate
                self._window_t0, self._n_states = self._clock(), 0
                self._first_t_s = self._last_t_s = state.t_s
            elif state.t_s > self._last_t_s:
                # a state re-sent with the same stamp (a paused run's heartbeat) is no period
                self._n_states += 1
                self._last_t_s = state.t_s

    def on_scene(self, scene: HapticScene, key: str) -> None:
        self.scenes.see(scene.seq)

    def _ask_info(self) -> None:
        key = self.bus.keys.info
        while not self._stop.is_set() and self.info is None:
            try:
                infos = self.bus.query(key, DeviceInfo, timeout_s=self.info_retry_s)
            except Exception:  # the session is closing
                return
            if infos:
                self.info = infos[0]
                i = self.info
                self._event(
                    "device_info",
                    f"{i.kind} {i.device_id}: stroke {i.stroke_m:g} m, state {i.state_rate_Hz:g} "
                    f"Hz, force limit {i.force_limit_N:g} N",
                )
                return
            self._stop.wait(0.1)

    # ------------------------------------------------------------------ the host's thread

    def _event(self, kind: str, detail: str, value: float = 0.0) -> None:
        with self._lock:
            self.events.append(Event(t_s=self._t_s, kind=kind, detail=detail, value=value))
        if kind in _NEWS:
            log.info("%s: %s", kind, detail)
        else:
            log.warning("%s: %s", kind, detail)

    def pop_events(self) -> list[Event]:
        with self._lock:
            out, self.events = self.events, []
        return out

    def alive(self) -> bool:
        return self.token.alive()

    def check(self, t_s: float, state: LeverState) -> str:
        """Why `state` must not be flown ("" when it may); call once an exchange step."""
        self._t_s = t_s
        self._watch_streams()
        if not self.token.alive():
            return f"device liveliness token {self.bus.keys.alive('device')} absent"
        info = self.info
        if info is None:
            return f"no DeviceInfo answer on {self.bus.keys.info} yet"
        lo, hi = -POSITION_MARGIN_M, info.stroke_m + POSITION_MARGIN_M
        if not lo <= state.position_m <= hi:
            why = (
                f"position_m={state.position_m:.4f} outside [{lo:g}, {hi:g}] m "
                f"(stroke {info.stroke_m:g} m +-{POSITION_MARGIN_M * 1e3:g} mm)"
            )
            self.rejected += 1
            self.bus.stats.rejected(self.bus.keys.state, why)
            if not self._out_of_range:
                self._out_of_range = True
                self._event("lever_state_rejected", why, state.position_m)
            return why
        if self._out_of_range:
            self._out_of_range = False
            self._event("lever_state_ok", f"position_m={state.position_m:.4f} within the stroke")
        return ""

    def _watch_streams(self) -> None:
        now = self._clock()
        for streams, attr, kind, key in (
            (self.scenes, "_second_scene_s", "second_scene_sender", self.bus.keys.scene),
            (self.states, "_second_state_s", "second_state_source", self.bus.keys.state),
        ):
            n = streams.sources()
            if n > 1 and now - getattr(self, attr) > 5.0:
                setattr(self, attr, now)
                self._event(
                    kind,
                    f"{n} publishers on {key} (seq sequences interleave): one device and one "
                    "scene sender a run; stop the extra `cosim lever` / `cosim check-lever` / "
                    "device, or give it another --run",
                    n,
                )
        with self._lock:
            t0 = self._window_t0
            if t0 is None or now - t0 < self.rate_window_s:
                return
            # the intervals between the window's states, over the span of their own stamps;
            # the next window starts at its newest state
            n, span_s = self._n_states, self._last_t_s - self._first_t_s
            self._n_states, self._window_t0, self._first_t_s = 0, now, self._last_t_s
        if span_s > 0:
            self._judge_rate(n / span_s, n)

    def _judge_rate(self, rate_Hz: float, n: int) -> None:
        info = self.info
        if info is None or n == 0 or not self.token.alive():
            return  # a lost device is a loss, not a rate problem
        self.rate_Hz = rate_Hz
        want = info.state_rate_Hz
        lo, hi = want * (1 - self.rate_tolerance), want * (1 + self.rate_tolerance)
        bad = not lo <= rate_Hz <= hi
        if bad and not self._rate_bad:
            self._event(
                "device_rate",
                f"{self.bus.keys.state} at {rate_Hz:.1f} Hz, its info says {want:g} Hz "
                f"(allowed {lo:g}-{hi:g} Hz, +-{self.rate_tolerance * 100:g} %)",
                rate_Hz,
            )
        elif not bad and self._rate_bad:
            self._event("device_rate_ok", f"{rate_Hz:.1f} Hz, within {lo:g}-{hi:g} Hz", rate_Hz)
        self._rate_bad = bad

    def stats(self) -> dict[str, Any]:
        i = self.info
        return {
            "device": None if i is None else f"{i.kind} {i.device_id}",
            "device_alive": self.token.alive(),
            "state_rate_Hz": None if self.rate_Hz is None else round(self.rate_Hz, 1),
            "positions_rejected": self.rejected,
            "scene_senders_max": self.scenes.max_sources,
            "state_sources_max": self.states.max_sources,
        }

    def close(self) -> None:
        self._stop.set()
        # the info thread ends before the session closes: a daemon thread left in a query at
        # the interpreter's exit can abort the process (`cosim lever`'s look did, CI of c29e9e5)
        self._thread.join(timeout=self.info_retry_s + 1.0)
        with contextlib.suppress(Exception):
            self.token.undeclare()
