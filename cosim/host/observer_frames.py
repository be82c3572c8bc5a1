"""Which frames the host puts for observers on host/observer (ObserverFrame): `FrameSchedule`.

An observer (the web view) draws plots with one sample per 0.05-6 s of simulated time and
panels at 10 Hz of wall time; the run's streams come at 100-200 Hz of simulated time, ~5,300
messages a wall second at x10, and each one costs its publisher and the observer's process
Zenoh's per-message work (docs/web.md, "Session 39"). The host has every part at each step:
it puts a frame at a run's start, on a grid of `rate_Hz` of simulated time and, whenever the
power-flow case, the failures or the active cues change, the frame of the step before the
change and of the change itself. A time per flow case (or cue) summed over the frames, each
interval given to the case of the frame that ends it (web/view.py), then equals the same sum
over every step (tests/cosim/test_observer_frames.py). `flush` puts the last step's frame if
it was not (before an event: a pause, the mission's end, a reset); `idle` a frame now and then
while the loop does not step (paused: a real device's handle still moves). At most two frames
a step: flow case or cues that changed at every step would give 200 a simulated second.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from cosim.contracts.messages import (
    AircraftState,
    HapticScene,
    LeverIntent,
    LeverState,
    ObserverFrame,
    PowertrainState,
)

IDLE_PERIOD_S = 0.2
"""Wall time between the frames put while paused."""


def _what(pt: PowertrainState, scene: HapticScene | None) -> tuple:
    return (pt.flow_case, tuple(pt.failures), tuple(scene.cues) if scene is not None else ())


class FrameSchedule:
    """`offer` each exchange step's parts; it returns the frames to put (0, 1 or 2)."""

    def __init__(self, rate_Hz: float, clock: Callable[[], float] = time.monotonic) -> None:
        if not rate_Hz > 0:
            raise ValueError(f"rate_Hz={rate_Hz!r}: must be > 0")
        self.rate_Hz = rate_Hz
        self.run = 0
        self._clock = clock
        self._idle_at = -1e18
        self.reset(0)

    def reset(self, run: int | None = None) -> None:
        """Start afresh (a run starts, or no one read for a while): the next offer is put."""
        if run is not None:
            self.run = run
        self._due = -1
        self._what: tuple | None = None
        self._held: ObserverFrame | None = None
        """The last step's frame when it was not put."""

    def frame(self, t_s, aircraft, powertrain, intent, state, scene, reads=()) -> ObserverFrame:
        return ObserverFrame(
            t_s=t_s, run=self.run, aircraft=aircraft, powertrain=powertrain, intent=intent,
            state=state, scene=scene, host_reads=reads,
        )  # fmt: skip

    def offer(
        self,
        t_s: float,
        aircraft: AircraftState,
        powertrain: PowertrainState,
        intent: LeverIntent | None,
        state: LeverState | None,
        scene: HapticScene | None,
        reads: tuple[tuple[str, int, int], ...] = (),
    ) -> list[ObserverFrame]:
        frame = self.frame(t_s, aircraft, powertrain, intent, state, scene, reads)
        what = _what(powertrain, scene)
        due = int(t_s * self.rate_Hz + 1e-9)
        out: list[ObserverFrame] = []
        if what != self._what:
            if self._held is not None:
                out.append(self._held)
            out.append(frame)
        elif due != self._due:
            out.append(frame)
        self._what = what
        self._due = due
        self._held = None if out and out[-1] is frame else frame
        return out

    def flush(self) -> list[ObserverFrame]:
        """The last step's frame if it was not put (then the schedule goes on from it)."""
        held, self._held = self._held, None
        return [held] if held is not None else []

    def idle(self, *parts) -> list[ObserverFrame]:
        """While the loop does not step: a frame of `parts` (as `offer`'s) every
        `IDLE_PERIOD_S` of wall time, after the held one."""
        now = self._clock()
        if now - self._idle_at < IDLE_PERIOD_S:
            return []
        self._idle_at = now
        return [*self.flush(), self.frame(*parts)]
