"""The view model: everything the browser shows, fed by (key, message) pairs.

Live runs (bus subscribers) and replays (a recording read back) feed the same `View`, so both
show the same thing. `View.feed` is cheap and thread-safe (it runs on Zenoh's dispatch thread
and must never hold it up); the renderer takes a `Snapshot` at its own rate (>= 20 Hz) and
draws from that copy. Nothing here imports viser or the bus.

Plots keep a decimated, bounded history (one sample per `Track.dt_s` of simulation time), so
that sending them to every browser tab stays small however fast the simulation runs.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import cosim.contracts.keys as K
from cosim.contracts.errors import require
from cosim.contracts.keys import KEY_TYPES, OBSERVED, PEERS, relative
from cosim.contracts.messages import (
    AircraftState,
    Command,
    HapticScene,
    LeverIntent,
    LeverState,
    PowertrainState,
)
from lever.mapping import PowerLeverMap

TOPICS: dict[str, type] = {k: KEY_TYPES[k] for k in OBSERVED}
"""The keys the view subscribes to (relative to `flightdeck/<run>/`) and their message types."""

topic = relative
"""`flightdeck/<run>/host/aircraft` -> `host/aircraft` (cosim.contracts.keys.relative)."""


@dataclass
class KeyStats:
    """Reception statistics of one key, for the bus-health panel."""

    count: int = 0
    rejected: int = 0
    lost: int = 0
    """Messages missing by the publisher's sequence numbers (gaps)."""
    last_seq: int = -1
    last_wall_s: float = 0.0
    last_t_s: float = 0.0
    arrivals_wall_s: deque = field(default_factory=lambda: deque(maxlen=400))

    def rate_Hz(self, now_wall_s: float, window_s: float = 2.0) -> float:
        """Messages a second over the last `window_s` of wall time."""
        n = sum(1 for t in self.arrivals_wall_s if now_wall_s - t <= window_s)
        return n / window_s


@dataclass(frozen=True, slots=True)
class TrackParams:
    dt_s: float
    """One plot sample per this much simulation time."""
    window_s: float
    """How much simulation time a plot shows."""

    def __post_init__(self) -> None:
        require(self.dt_s > 0, "dt_s", self.dt_s, "> 0")
        require(self.window_s >= self.dt_s, "window_s", self.window_s, ">= dt_s")

    @property
    def capacity(self) -> int:
        return math.ceil(self.window_s / self.dt_s) + 1


class Track:
    """A decimated, bounded time series of several columns (x = simulation time)."""

    def __init__(self, params: TrackParams, columns: tuple[str, ...]) -> None:
        self.params = params
        self.columns = columns
        self.rows: deque[tuple[float, ...]] = deque(maxlen=params.capacity)
        self._next_t_s = -math.inf

    def add(self, t_s: float, *values: float) -> bool:
        """Keep the sample if a `dt_s` has passed since the last one kept; True if kept."""
        dt = self.params.dt_s
        if t_s < self._next_t_s - 1e-6 * dt:
            return False
        self.rows.append((t_s, *values))
        # the next sample on the dt grid (not t_s + dt: that drifts later with every sample)
        self._next_t_s = (math.floor(t_s / dt + 1e-6) + 1) * dt
        return True

    def clear(self) -> None:
        self.rows.clear()
        self._next_t_s = -math.inf

    def arrays(self) -> tuple[list[float], ...]:
        """(t, col1, col2, ...) as lists, oldest first."""
        if not self.rows:
            return tuple([] for _ in range(len(self.columns) + 1))
        return tuple(list(c) for c in zip(*self.rows, strict=True))


@dataclass(frozen=True, slots=True)
class TrailPoint:
    east_m: float
    north_m: float
    up_m: float
    flow_case: str


@dataclass(frozen=True)
class Snapshot:
    """A consistent copy of the view for one frame."""

    t_s: float
    aircraft: AircraftState | None
    powertrain: PowertrainState | None
    lever: LeverState | None
    scene: HapticScene | None
    intent: LeverIntent | None
    trail: tuple[TrailPoint, ...]
    trail_epoch: int
    """Bumped whenever the trail was cleared (reset, replay seek): the renderer redraws it."""
    power: tuple[list[float], ...]
    soc: tuple[list[float], ...]
    lever_track: tuple[list[float], ...]
    force: tuple[list[float], ...]
    stats: dict[str, dict[str, float]]
    peers: dict[str, bool]
    events: tuple[str, ...]
    lever_host_lag_s: float | None
    """Simulation time of the host's powertrain minus that of the lever's state (exchange lag)."""


class View:
    """The state of one run as the browser shows it; feed it (key, message) pairs."""

    def __init__(
        self,
        lever_map: PowerLeverMap | None = None,
        power: TrackParams = TrackParams(dt_s=0.1, window_s=300.0),
        soc: TrackParams = TrackParams(dt_s=1.0, window_s=3600.0),
        lever: TrackParams = TrackParams(dt_s=0.02, window_s=30.0),
        trail_step_m: float = 15.0,
        trail_max: int = 20_000,
    ) -> None:
        require(trail_step_m > 0, "trail_step_m", trail_step_m, "> 0")
        self.lever_map = lever_map or PowerLeverMap()
        self._lock = threading.Lock()
        self.trail_step_m = trail_step_m
        self.trail_max = trail_max
        self.power = Track(power, ("powerd_kW", "powera_kW", "shaft_kW"))
        self.soc = Track(soc, ("soc_pct",))
        self.lever_track = Track(lever, ("position_mm", "intent_mm"))
        self.force = Track(lever, ("force_ref_N", "force_meas_N", "force_error_N"))
        self.latest: dict[str, Any] = {}
        self.stats: dict[str, KeyStats] = {}
        self.peers: dict[str, bool] = {p: False for p in PEERS}
        self.events: deque[str] = deque(maxlen=12)
        self.trail: list[TrailPoint] = []
        self.trail_epoch = 0
        self.t_s = 0.0
        self._prev_failures: tuple[str, ...] = ()

    # ---- feeding ---------------------------------------------------------------------------

    def feed(self, key: str, msg: Any, wall_s: float | None = None) -> None:
        """Take one decoded message received on `key` (absolute or relative)."""
        name = topic(key)
        wall = time.monotonic() if wall_s is None else wall_s
        with self._lock:
            st = self.stats.setdefault(name, KeyStats())
            seq = getattr(msg, "seq", -1)
            if st.last_seq >= 0 and seq > st.last_seq + 1:
                st.lost += seq - st.last_seq - 1
            st.count += 1
            st.last_seq = seq
            st.last_wall_s = wall
            st.arrivals_wall_s.append(wall)
            t_s = float(getattr(msg, "t_s", self.t_s))
            st.last_t_s = t_s
            if name in (K.POWERTRAIN, K.AIRCRAFT) and t_s < self.t_s - 1.0:
                self._clear_locked()  # the run was reset: start the picture afresh
            self.latest[name] = msg
            if name.startswith("cmd/") and isinstance(msg, Command):
                self._event_locked(t_s, f"command {msg.name} {msg.value}".strip())
                return
            if name.startswith("host/") or name.startswith(K.STATE):
                self.t_s = max(self.t_s, t_s)
            if isinstance(msg, PowertrainState):
                self._powertrain_locked(msg)
            elif isinstance(msg, AircraftState):
                self._aircraft_locked(msg)
            elif isinstance(msg, LeverState):
                self._lever_locked(msg)
            elif name == K.EVENTS:
                self._event_locked(t_s, _event_text(msg))

    def reject(self, key: str, reason: str = "") -> None:
        """Count a payload on `key` that did not decode."""
        with self._lock:
            self.stats.setdefault(topic(key), KeyStats()).rejected += 1

    def set_rejected(self, key: str, n: int) -> None:
        """Set the rejection count of `key` from the bus's own counters."""
        with self._lock:
            self.stats.setdefault(topic(key), KeyStats()).rejected = n

    def set_peer(self, peer: str, alive: bool) -> None:
        """Liveliness of `alive/<peer>` (a key or just the peer name)."""
        name = topic(peer).removeprefix("alive/")
        with self._lock:
            was = self.peers.get(name)
            self.peers[name] = alive
            if was is not None and was != alive:
                self._event_locked(self.t_s, f"{name} {'joined' if alive else 'lost'}")

    def clear(self) -> None:
        """Forget the run (a replay seek feeds it again from an earlier time)."""
        with self._lock:
            self._clear_locked()
            self.latest.clear()
            self.events.clear()
            self.t_s = 0.0

    def set_trail(self, points: list[TrailPoint]) -> None:
        """Replace the trail (a replay seek gives the whole path up to the new time at once)."""
        with self._lock:
            self.trail = list(points[-self.trail_max :])
            self.trail_epoch += 1

    def _clear_locked(self) -> None:
        for track in (self.power, self.soc, self.lever_track, self.force):
            track.clear()
        self.trail = []
        self.trail_epoch += 1
        self.t_s = 0.0

    def _event_locked(self, t_s: float, text: str) -> None:
        self.events.appendleft(f"{t_s:8.1f} s  {text}")

    def _powertrain_locked(self, pt: PowertrainState) -> None:
        self.power.add(pt.t_s, pt.powerd_W / 1e3, pt.powera_W / 1e3, pt.power_shaft_W / 1e3)
        self.soc.add(pt.t_s, 100.0 * pt.soc_norm)
        prev = self._prev_failures
        now = tuple(pt.failures)
        if now != prev:
            for f in now:
                if f not in prev:
                    self._event_locked(pt.t_s, f"failure: {f}")
            for f in prev:
                if f not in now:
                    self._event_locked(pt.t_s, f"repaired: {f}")
            self._prev_failures = now

    def _aircraft_locked(self, ac: AircraftState) -> None:
        pt = self.latest.get(K.POWERTRAIN)
        case = pt.flow_case if pt is not None else ""
        p = TrailPoint(ac.east_m, ac.north_m, ac.up_m, case)
        if self.trail:
            last = self.trail[-1]
            d = math.dist((last.east_m, last.north_m, last.up_m), (p.east_m, p.north_m, p.up_m))
            if d < self.trail_step_m and case == last.flow_case:
                return
        self.trail.append(p)
        if len(self.trail) > self.trail_max:
            del self.trail[: len(self.trail) - self.trail_max]
            self.trail_epoch += 1

    def _lever_locked(self, lv: LeverState) -> None:
        intent = self.latest.get(K.INTENT)
        intent_mm = 1e3 * intent.position_m if intent is not None else math.nan
        if self.lever_track.add(lv.t_s, 1e3 * lv.position_m, intent_mm):
            err = lv.force_ref_N - lv.force_meas_N
            self.force.add(lv.t_s, lv.force_ref_N, lv.force_meas_N, err)

    # ---- reading ---------------------------------------------------------------------------

    def snapshot(self, now_wall_s: float | None = None) -> Snapshot:
        now = time.monotonic() if now_wall_s is None else now_wall_s
        with self._lock:
            pt = self.latest.get(K.POWERTRAIN)
            lv = self.latest.get(K.STATE)
            lag = pt.t_s - lv.t_s if pt is not None and lv is not None else None
            stats = {
                k: {
                    "count": s.count,
                    "rate_Hz": s.rate_Hz(now),
                    "age_ms": 1e3 * (now - s.last_wall_s) if s.count else math.inf,
                    "rejected": s.rejected,
                    "lost": s.lost,
                }
                for k, s in sorted(self.stats.items())
            }
            return Snapshot(
                t_s=self.t_s,
                aircraft=self.latest.get(K.AIRCRAFT),
                powertrain=pt,
                lever=lv,
                scene=self.latest.get(K.SCENE),
                intent=self.latest.get(K.INTENT),
                trail=tuple(self.trail),
                trail_epoch=self.trail_epoch,
                power=self.power.arrays(),
                soc=self.soc.arrays(),
                lever_track=self.lever_track.arrays(),
                force=self.force.arrays(),
                stats=stats,
                peers=dict(self.peers),
                events=tuple(self.events),
                lever_host_lag_s=lag,
            )


def _event_text(msg: Any) -> str:
    for attr in ("text", "message", "name", "kind"):
        v = getattr(msg, attr, None)
        if isinstance(v, str) and v:
            detail = getattr(msg, "detail", "") or getattr(msg, "value", "")
            return f"{v} {detail}".strip()
    return type(msg).__name__
