"""Which exchange steps the host puts an ObserverFrame for (host/observer): `FrameSchedule`.

An observer (the web view) draws plots with one sample per 0.05-6 s of simulated time and
panels at 10 Hz of wall time; the run's streams come at 100-200 Hz of simulated time, ~5,300
messages a wall second at x10, and each one costs its publisher and the observer's process
Zenoh's per-message work (docs/web.md, "Session 39"). The host has every part at each step:
it puts a frame on the aircraft's grid (`rate_Hz` of simulated time) and, whenever the
power-flow case, the failures or the active cues change, the frame of the step before the
change and of the change itself. A time per flow case (or cue) summed over the frames, each
interval given to the case of the frame that ends it (web/view.py), then differs from the same
sum over every step by at most one exchange step a change.
"""

from __future__ import annotations

from cosim.contracts.messages import (
    AircraftState,
    HapticScene,
    LeverIntent,
    LeverState,
    ObserverFrame,
    PowertrainState,
)


def _what(pt: PowertrainState, scene: HapticScene | None) -> tuple:
    return (pt.flow_case, tuple(pt.failures), tuple(scene.cues) if scene is not None else ())


class FrameSchedule:
    """`offer` each exchange step's parts; it returns the frames to put (0, 1 or 2)."""

    def __init__(self, rate_Hz: float) -> None:
        if not rate_Hz > 0:
            raise ValueError(f"rate_Hz={rate_Hz!r}: must be > 0")
        self.rate_Hz = rate_Hz
        self._due = -1
        self._what: tuple | None = None
        self._held: ObserverFrame | None = None
        """The last step's frame when it was not put (put before a change)."""

    def reset(self) -> None:
        """A run starts: its first step is put."""
        self._due = -1
        self._what = None
        self._held = None

    def offer(
        self,
        t_s: float,
        aircraft: AircraftState,
        powertrain: PowertrainState,
        intent: LeverIntent | None,
        state: LeverState | None,
        scene: HapticScene | None,
    ) -> list[ObserverFrame]:
        frame = ObserverFrame(
            t_s=t_s,
            aircraft=aircraft,
            powertrain=powertrain,
            intent=intent,
            state=state,
            scene=scene,
        )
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
