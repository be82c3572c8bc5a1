"""Replay a recording in the live view: a `Player` feeds a `View` up to a time, and scrubs.

The recording is read once (`cosim.host.recording.read_recording`, (key, t_s, msg) in time order)
into one time-sorted list. `seek(t_s)` clears the view and feeds it the last `window_s` before
`t_s` (enough for every plot) plus, for each key, its newest message before that window, and
sets the whole flight-path trail up to `t_s` at once; `advance(wall_dt_s)` plays on at `speed`.
"""

from __future__ import annotations

import bisect
import threading
from collections.abc import Iterable
from typing import Any

import cosim.contracts.keys as K
from web.view import TOPICS, TrailPoint, View, topic


class Player:
    def __init__(
        self, records: Iterable[tuple[str, float, Any]], view: View, window_s: float = 120.0
    ):
        self.view = view
        self.window_s = window_s
        self.records: list[tuple[float, str, Any]] = []
        for key, t_s, msg in records:
            name = topic(key)
            if name in TOPICS or name.startswith("cmd/"):
                self.records.append((float(t_s), name, msg))
        self.records.sort(key=lambda r: r[0])
        self.times = [r[0] for r in self.records]
        self.end_s = self.times[-1] if self.times else 0.0
        self.by_topic: dict[str, list[int]] = {}
        for i, (_, name, _) in enumerate(self.records):
            self.by_topic.setdefault(name, []).append(i)
        # the timeline starts where the picture is complete: the first aircraft and powertrain
        firsts = [
            self.times[self.by_topic[k][0]]
            for k in (K.AIRCRAFT, K.POWERTRAIN)
            if k in self.by_topic
        ]
        self.start_s = max(firsts) if firsts else (self.times[0] if self.times else 0.0)
        self._trail, self._trail_t = self._build_trail()
        self.t_s = self.start_s
        self._i = 0
        self.playing = False
        self.speed = 1.0
        self._lock = threading.Lock()
        self.seek(self.start_s)

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def _build_trail(self) -> tuple[list[TrailPoint], list[float]]:
        """The trail as a live view would have drawn it (same decimation, same flow cases)."""
        v = View(trail_step_m=self.view.trail_step_m, trail_max=self.view.trail_max)
        points: list[TrailPoint] = []
        times: list[float] = []
        for t_s, name, msg in self.records:
            if name not in (K.AIRCRAFT, K.POWERTRAIN):
                continue
            v.feed(name, msg, wall_s=0.0)
            if len(v.trail) > len(points):
                points.append(v.trail[-1])
                times.append(t_s)
        return points, times

    def seek(self, t_s: float) -> None:
        """Show the run as it was at `t_s` (clamped to the recording)."""
        t_s = min(max(t_s, self.start_s), self.end_s)
        with self._lock:
            self.view.clear()
            i1 = bisect.bisect_right(self.times, t_s)
            i0 = bisect.bisect_left(self.times, t_s - self.window_s)
            older = []
            for idx in self.by_topic.values():
                k = bisect.bisect_left(idx, i0) - 1
                if k >= 0:
                    older.append(idx[k])
            for i in sorted(older):
                self._feed(i)
            for i in range(i0, i1):
                self._feed(i)
            n = bisect.bisect_right(self._trail_t, t_s)
            self.view.set_trail(self._trail[:n])
            self._i = i1
            self.t_s = t_s

    def advance(self, wall_dt_s: float) -> None:
        """Play on by `wall_dt_s` of wall time at `speed` (nothing when paused)."""
        if not self.playing:
            return
        with self._lock:
            t_new = min(self.t_s + wall_dt_s * self.speed, self.end_s)
            i1 = bisect.bisect_right(self.times, t_new)
            for i in range(self._i, i1):
                self._feed(i)
            self._i = i1
            self.t_s = t_new
            if t_new >= self.end_s:
                self.playing = False

    def _feed(self, i: int) -> None:
        _, name, msg = self.records[i]
        self.view.feed(name, msg)
