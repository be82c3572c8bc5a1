"""The view model: everything the browser shows, fed by (key, message) pairs.

Live runs (bus subscribers) and replays (a recording read back) feed the same `View`, so both
show the same thing. `View.feed` is cheap and thread-safe (it runs on Zenoh's dispatch thread
and must never hold it up); the renderer takes a `Snapshot` at its own rate (>= 20 Hz) and
draws from that copy. Nothing here imports viser or the bus.

Plots keep a decimated, bounded history (one sample per `Track.dt_s` of simulation time), so
that sending them to every browser tab stays small however fast the simulation runs. Every
sample has an index (`Track.total`): the renderer sends a tab only the samples it has not had.

One clock: the view's time is the host's simulated time (host/* messages only); the lever's
stream is shown beside it, never mixed into it. The picture is cleared only when a run
(re)starts: the host's `start` event (a new run, a reset, a scenario choice) or `clear()`
(a replay seek), never because one stream's time is behind another's.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import cosim.contracts.keys as K
from cosim.contracts.errors import require
from cosim.contracts.keys import CARRIED, KEY_TYPES, LIVE_OBSERVED, OBSERVED, PEERS, relative
from cosim.contracts.messages import (
    AircraftState,
    Command,
    HapticScene,
    LeverIntent,
    LeverState,
    ObserverFrame,
    PowertrainState,
)
from lever.mapping import PowerLeverMap

TOPICS: dict[str, type] = {k: KEY_TYPES[k] for k in OBSERVED}
"""The run's streams the view shows (relative to `flightdeck/<run>/`) and their message types:
what a replay feeds it from a recording."""

LIVE_TOPICS: dict[str, type] = {k: KEY_TYPES[k] for k in LIVE_OBSERVED}
"""What a live view subscribes to: the host's events and its frames (host/observer), which
carry the streams of `TOPICS` (cosim.contracts.messages.ObserverFrame)."""

_FIELD = {K.SCENE: "scene", K.INTENT: "intent", K.POWERTRAIN: "powertrain",
          K.AIRCRAFT: "aircraft", K.STATE: "state"}  # fmt: skip
"""A carried stream's field in an ObserverFrame."""

topic = relative
"""`flightdeck/<run>/host/aircraft` -> `host/aircraft` (cosim.contracts.keys.relative)."""


@dataclass
class KeyStats:
    """Reception statistics of one publisher on one key, for the bus-health panel."""

    count: int = 0
    rejected: int = 0
    lost: int = 0
    """Messages missing by the publisher's sequence numbers (gaps)."""
    last_seq: int = -1
    last_wall_s: float = 0.0
    last_t_s: float = 0.0
    arrivals_wall_s: deque = field(default_factory=lambda: deque(maxlen=400))
    carried: bool = False
    """A stream seen inside host/observer's frames (a few of its messages, the host's newest at
    each frame): `count` is the messages seen, the rate is the publisher's own (its seq advance
    a wall second) and `lost` is -1, unknown to the view (the host reads the stream)."""
    seq_marks: deque = field(default_factory=lambda: deque(maxlen=400))
    """(wall time, seq) of each message seen (carried streams)."""

    def mark(self, wall_s: float, n: int) -> None:
        """A carried stream's counter at `wall_s` (its seq, or the host's received count): one
        lower than the last starts the marks again (a new run's stream, a new host)."""
        if self.seq_marks and n < self.seq_marks[-1][1]:
            self.seq_marks.clear()
        self.seq_marks.append((wall_s, n))
        self.last_wall_s = wall_s

    def rate_Hz(self, now_wall_s: float, window_s: float = 2.0) -> float:
        """Messages a second over the last `window_s` of wall time. The arrivals older than
        the window are dropped as it goes (each is looked at once: it ran at every frame over
        every key's 400 arrivals, ~10 % of the view's Python at x10); when the window holds
        more arrivals than are kept (lever/state at x10: 2000 a second), the rate is the kept
        ones' over their span (it read 200 Hz there: 400 in 2 s)."""
        if self.carried:
            marks = self.seq_marks
            while marks and now_wall_s - marks[0][0] > window_s:
                marks.popleft()
            if len(marks) < 2 or marks[-1][0] <= marks[0][0]:
                return 0.0
            return max(0, marks[-1][1] - marks[0][1]) / (marks[-1][0] - marks[0][0])
        arr = self.arrivals_wall_s
        while arr and now_wall_s - arr[0] > window_s:
            arr.popleft()
        n = len(arr)
        if n == arr.maxlen and n > 1 and arr[-1] > arr[0]:
            return (n - 1) / (arr[-1] - arr[0])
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
    """A decimated, bounded time series of several columns (x = simulation time).

    Sample `i` (0-based since the last clear) is kept while `i >= total - capacity`; `epoch`
    is bumped by each clear, so a reader that remembers (epoch, index) gets only what is new.
    """

    def __init__(self, params: TrackParams, columns: tuple[str, ...]) -> None:
        self.params = params
        self.columns = columns
        self.rows: deque[tuple[float, ...]] = deque(maxlen=params.capacity)
        self._next_t_s = -math.inf
        self.total = 0
        """Samples added since the last clear (the next sample's index)."""
        self.epoch = 0

    def add(self, t_s: float, *values: float) -> bool:
        """Keep the sample if a `dt_s` has passed since the last one kept; True if kept."""
        dt = self.params.dt_s
        if t_s < self._next_t_s - 1e-6 * dt:
            return False
        self.rows.append((t_s, *values))
        self.total += 1
        # the next sample on the dt grid (not t_s + dt: that drifts later with every sample)
        self._next_t_s = (math.floor(t_s / dt + 1e-6) + 1) * dt
        return True

    def clear(self) -> None:
        self.rows.clear()
        self._next_t_s = -math.inf
        self.total = 0
        self.epoch += 1

    def since(self, index: int) -> tuple[int, list[tuple[float, ...]]]:
        """(first index, rows) of the kept samples with index >= `index`."""
        first = self.total - len(self.rows)
        start = max(index, first)
        n = self.total - start
        if n <= 0:
            return self.total, []
        rows = self.rows
        return start, [rows[i] for i in range(len(rows) - n, len(rows))]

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
    tracks: dict[str, tuple[int, int]]
    """Plot name -> (epoch, total): what changed since a frame (data from `View.samples`)."""
    stats: dict[str, dict[str, float]]
    peers: dict[str, bool]
    events: tuple[str, ...]
    lever_host_lag_s: float | None
    """Simulation time of the host's powertrain minus that of the lever's state (exchange lag)."""
    speed: float | None = None
    """The run's speed factor: the host's last `speed` event, else measured (sim s / wall s)."""
    scenario: str = ""
    """The run's scenario, from the host's `start` event ("" until one is seen)."""
    paused: bool = False
    summary: dict[str, Any] | None = None
    """At the mission's end (the host's `completed` / `time_limit` event): its figures."""
    flow_time_s: dict[str, float] = field(default_factory=dict)
    cue_time_s: dict[str, float] = field(default_factory=dict)
    lever_losses: int = 0


class View:
    """The state of one run as the browser shows it; feed it (key, message) pairs."""

    def __init__(
        self,
        lever_map: PowerLeverMap | None = None,
        # ~600 samples a plot: two a pixel of a plot ~300 px wide
        power: TrackParams = TrackParams(dt_s=0.5, window_s=300.0),
        soc: TrackParams = TrackParams(dt_s=6.0, window_s=3600.0),
        lever: TrackParams = TrackParams(dt_s=0.05, window_s=30.0),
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
        self.tracks = {
            "power": self.power,
            "soc": self.soc,
            "lever": self.lever_track,
            "force": self.force,
        }
        self.run_epoch = 0
        """Bumped at each run start (the host's `start` event) and clear()."""
        self.scenario = ""
        self._speed_event: float | None = None
        self._rate: deque[tuple[float, float]] = deque(maxlen=64)
        """(wall, host sim time) of recent host messages: the measured speed factor."""
        self.paused = False
        self.summary: dict[str, Any] | None = None
        self.flow_time_s: dict[str, float] = {}
        self.cue_time_s: dict[str, float] = {}
        self.lever_losses = 0
        self._pt_prev_t: float | None = None
        self._soc0: float | None = None
        self._soc_min: float | None = None
        self._fuel0: float | None = None
        self._t0_s: float | None = None
        self._run = 0
        """The run's number (its `start` event's value, or its frames')."""
        self._summary_at: tuple[float, str, str] | None = None
        self.frames_dropped = 0
        """Frames older than the run's first (a reset's old frames read after its start)."""

    # ---- feeding ---------------------------------------------------------------------------

    def feed(self, key: str, msg: Any, wall_s: float | None = None) -> None:
        """Take one decoded message received on `key` (absolute or relative): a stream's
        message, an event, a command, or an ObserverFrame (its parts, `_frame_locked`)."""
        name = topic(key)
        wall = time.monotonic() if wall_s is None else wall_s
        with self._lock:
            if isinstance(msg, ObserverFrame):
                self._frame_locked(name, msg, wall)
            else:
                self._feed_locked(name, msg, wall)

    def _count_locked(self, line: str, seq: int, wall: float, t_s: float) -> KeyStats:
        st = self.stats.setdefault(line, KeyStats())
        if st.last_seq >= 0 and seq > st.last_seq + 1:
            st.lost += seq - st.last_seq - 1
        st.count += 1
        st.last_seq = seq  # a lower one: the publisher restarted (not a loss)
        st.last_wall_s = wall
        st.arrivals_wall_s.append(wall)
        st.last_t_s = t_s
        return st

    def _frame_locked(self, name: str, frame: ObserverFrame, wall: float) -> None:
        """A frame of the host's (host/observer): counted under its key, then each part it
        carries taken as a message of its stream (`CARRIED` order), once: a part the view has
        already (the same seq and time as its stream's newest) is not taken again. A frame of
        an older run than the last `start` event's (a reset's old frames read after it) is
        counted and dropped; a new host process (its frames' seq starts again) is followed."""
        last = self.stats[name].last_seq if name in self.stats else -1
        self._count_locked(name, frame.seq, wall, frame.t_s)
        if frame.seq < last:  # a new host process: its runs are numbered from 1 again
            self._run = min(self._run, frame.run)
        if frame.run < self._run:
            self.frames_dropped += 1
            return
        self._run = frame.run
        for part_name in CARRIED:
            part = getattr(frame, _FIELD[part_name])
            if part is None:
                continue
            have = self.latest.get(part_name)
            if have is not None and have.seq == part.seq and have.t_s == part.t_s:
                continue
            self._feed_locked(part_name, part, wall, carried=True)
        for key, received, rejected in frame.host_reads:
            st = self._carried_locked(f"{key} (read by the host)")
            st.count, st.rejected = received, rejected
            st.mark(wall, received)
        if self._summary_at is not None:  # frames of the mission's last steps, read after its end
            self.summary = self._summary_locked(*self._summary_at)

    def _carried_locked(self, line: str) -> KeyStats:
        """The bus-health line of a stream seen through the host's frames (made on first use)."""
        st = self.stats.get(line)
        if st is None:
            st = self.stats[line] = KeyStats(carried=True, lost=-1)
        return st

    def _feed_locked(self, name: str, msg: Any, wall: float, carried: bool = False) -> None:
        # one line a publisher: two publishers on one key (the host's pilot and the web's
        # virtual lever on lever/intent) have unrelated sequence counters
        source = getattr(msg, "source", "")
        seq = getattr(msg, "seq", -1)
        t_s = float(getattr(msg, "t_s", self.t_s))
        if carried:
            st = self._carried_locked(f"{name} ({source + ', ' if source else ''}in {K.OBSERVER})")
            st.count += 1
            st.last_seq, st.last_t_s = seq, t_s
            st.mark(wall, seq)
        else:
            self._count_locked(f"{name} ({source})" if source else name, seq, wall, t_s)
        if name == K.EVENTS and getattr(msg, "kind", "") == "start":
            self._clear_locked()  # a run (re)starts: the picture starts afresh
            self.run_epoch += 1
            self.scenario = getattr(msg, "detail", "") or self.scenario
            self.summary = None
            self.paused = False
            self.t_s = t_s
            # the run's number (cosim.host.mission): frames of an older run are dropped
            self._run = _run_number(getattr(msg, "value", 0))
        self.latest[name] = msg
        if name.startswith("cmd/") and isinstance(msg, Command):
            self._event_locked(t_s, f"command {msg.name} {msg.value}".strip())
            return
        if name.startswith("host/"):  # the host's clock only: the view's time
            if t_s >= self.t_s:
                self.t_s = t_s
            if name != K.EVENTS:
                self._rate.append((wall, t_s))
        if isinstance(msg, PowertrainState):
            self._powertrain_locked(msg)
        elif isinstance(msg, AircraftState):
            self._aircraft_locked(msg)
        elif isinstance(msg, LeverState):
            self._lever_locked(msg)
        elif isinstance(msg, HapticScene):
            pass
        elif name == K.EVENTS:
            self._host_event_locked(t_s, msg)
            self._event_locked(t_s, _event_text(msg))

    def _host_event_locked(self, t_s: float, ev: Any) -> None:
        kind = getattr(ev, "kind", "")
        if kind == "speed":
            with contextlib.suppress(ValueError):
                self._speed_event = float(getattr(ev, "detail", "") or ev.value)
        elif kind == "pause":
            self.paused = True
        elif kind in ("resume", "start", "reset"):
            self.paused = False
        elif kind == "lever_lost":
            self.lever_losses += 1
        elif kind in ("completed", "time_limit"):
            self._summary_at = (t_s, kind, getattr(ev, "detail", ""))
            self.summary = self._summary_locked(*self._summary_at)

    def _summary_locked(self, t_s: float, kind: str, detail: str) -> dict[str, Any]:
        """The mission's figures as this view saw them (flown time, energy, flow cases, cues)."""
        pt = self.latest.get(K.POWERTRAIN)
        out: dict[str, Any] = {
            "end": "completed" if kind == "completed" else f"time limit {detail}".strip(),
            "sim_time_s": t_s - (self._t0_s if self._t0_s is not None else 0.0),
            "flow_time_s": dict(sorted(self.flow_time_s.items())),
            "cue_time_s": dict(sorted(self.cue_time_s.items(), key=lambda kv: -kv[1])),
            "lever_losses": self.lever_losses,
        }
        if pt is not None:
            out["soc_final_pct"] = 100.0 * pt.soc_norm
            if self._soc_min is not None:
                out["soc_min_pct"] = 100.0 * self._soc_min
            if self._fuel0 is not None:
                out["fuel_used_kg"] = self._fuel0 - pt.fuel_kg
            out["failures"] = list(pt.failures)
        if kind == "completed" and detail:
            out["phases"] = detail
        return out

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
            if name == "host" and not alive:
                self._run = 0  # the next host numbers its runs from 1 again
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
        self.flow_time_s = {}
        self.cue_time_s = {}
        self.lever_losses = 0
        self._pt_prev_t = None
        self._soc0 = self._soc_min = self._fuel0 = self._t0_s = None
        self._summary_at = None
        self._rate.clear()

    def _event_locked(self, t_s: float, text: str) -> None:
        self.events.appendleft(f"{t_s:8.1f} s  {text}")

    def _powertrain_locked(self, pt: PowertrainState) -> None:
        prev_t = self._pt_prev_t
        if prev_t is None:
            self._soc0, self._soc_min, self._fuel0 = pt.soc_norm, pt.soc_norm, pt.fuel_kg
            self._t0_s = self._t0_s if self._t0_s is not None else pt.t_s
        elif pt.t_s > prev_t:
            dt = pt.t_s - prev_t
            case = pt.flow_case or "none"
            self.flow_time_s[case] = self.flow_time_s.get(case, 0.0) + dt
            sc = self.latest.get(K.SCENE)
            if sc is not None:
                for c in sc.cues:
                    self.cue_time_s[c] = self.cue_time_s.get(c, 0.0) + dt
            if self._soc_min is None or pt.soc_norm < self._soc_min:
                self._soc_min = pt.soc_norm
        self._pt_prev_t = pt.t_s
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

    def samples(
        self, name: str, epoch: int, index: int
    ) -> tuple[int, int, list[tuple[float, ...]]]:
        """(epoch, first index, rows) of plot `name`: the samples from `index` on if `epoch` is
        still the track's, else all it keeps (it was cleared)."""
        with self._lock:
            tr = self.tracks[name]
            start, rows = tr.since(index if epoch == tr.epoch else 0)
            return tr.epoch, start, rows

    def _speed_locked(self, now: float) -> float | None:
        if self._speed_event is not None:
            return self._speed_event
        r = self._rate
        if len(r) >= 8 and r[-1][0] - r[0][0] > 0.5 and now - r[-1][0] < 1.0:
            return (r[-1][1] - r[0][1]) / (r[-1][0] - r[0][0])
        return None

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
                tracks={k: (t.epoch, t.total) for k, t in self.tracks.items()},
                stats=stats,
                peers=dict(self.peers),
                events=tuple(self.events),
                lever_host_lag_s=lag,
                speed=self._speed_locked(now),
                scenario=self.scenario,
                paused=self.paused,
                summary=self.summary,
                flow_time_s=dict(self.flow_time_s),
                cue_time_s=dict(self.cue_time_s),
                lever_losses=self.lever_losses,
            )


def _run_number(value: Any) -> int:
    """A `start` event's value as a run number: 0 (none) unless a whole number in [0, 2^31)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return 0
    return int(v) if math.isfinite(v) and 0 <= v < 2**31 and v == int(v) else 0


def _event_text(msg: Any) -> str:
    for attr in ("text", "message", "name", "kind"):
        v = getattr(msg, attr, None)
        if isinstance(v, str) and v:
            detail = getattr(msg, "detail", "") or getattr(msg, "value", "")
            return f"{v} {detail}".strip()
    return type(msg).__name__
