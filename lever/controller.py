"""The lever controller: cue logic in front of a device, one exchange step at a time.

Each exchange (100 Hz by default): the cue logic turns the powertrain state and the lever's
last position into a haptic scene, the device gets the scene, runs its 10 kHz kernel for the
step's ticks with the hand's intent, and reports its state. The same object runs inside the
host (in-process) and inside the `cosim lever` process (over the bus), and `build(spec)` is the
one place it is built, from the spec the host sends to `cosim lever`
(cosim.contracts.spec.LeverControllerSpec).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol

from cosim.contracts.clock import TICK_HZ
from cosim.contracts.errors import UserError
from cosim.contracts.messages import HapticScene, LeverIntent, LeverState, PowertrainState
from cosim.contracts.spec import LeverControllerSpec
from lever.cues import CueLogic, CueParams
from lever.device import SimLever
from lever.human import HANDS
from lever.mapping import PowerLeverMap


class Device(Protocol):
    """What the controller needs of a device (lever.device.SimLever has it)."""

    def set_scene(self, scene: HapticScene | None) -> None: ...

    def advance(self, n_ticks: int, intent_m: float) -> None: ...

    def state(self, t_s: float = ..., seq: int = ..., step: int = ...) -> LeverState: ...


class LeverController:
    """Cue logic + device. `exchange` is one exchange step; it returns the scene and the state.

    With no intent (no hand on the lever, or none received yet) the hand keeps its last
    intended position; before any intent it holds the lever where it started.
    """

    def __init__(
        self,
        cues: CueLogic,
        device: Device,
        exchange_ticks: int = 100,
        refresh_ticks: int = 300,
    ) -> None:
        """`refresh_ticks`: an unchanged scene is given to the device again at least this often
        (30 ms), inside the device's scene watchdog (50 ms by default)."""
        if exchange_ticks <= 0:
            raise ValueError(f"exchange_ticks={exchange_ticks!r}: must be > 0")
        self.cues = cues
        self.device = device
        self.exchange_ticks = exchange_ticks
        self._dt_s = exchange_ticks / TICK_HZ
        self._seq = 0
        self.last_state: LeverState = device.state(t_s=0.0, seq=0, step=-1)
        self._intent_m = self.last_state.position_m
        self.last_scene: HapticScene | None = None
        self.refresh_ticks = refresh_ticks
        self._since_set = 0

    def exchange(
        self,
        step: int,
        t_s: float,
        pt: PowertrainState | None,
        intent: LeverIntent | None,
        cues_on: bool = True,
    ) -> tuple[HapticScene, LeverState]:
        """One exchange step starting at `t_s`; the state returned is at `t_s` + one step.

        With no powertrain state (none received yet) the scene is the neutral one.
        """
        if intent is not None:
            self._intent_m = intent.position_m
        if pt is None:
            scene = self.cues.neutral_scene(t_s)
        else:
            scene = self.cues.scene(pt, self.last_state.position_m, cues_on)
        # a reissued scene (same object: nothing changed) needs no new set_scene, except to
        # keep the device's watchdog fed
        if scene is not self.last_scene or self._since_set >= self.refresh_ticks:
            self.device.set_scene(scene)
            self._since_set = 0
        self._since_set += self.exchange_ticks
        self.last_scene = scene
        self.device.advance(self.exchange_ticks, self._intent_m)
        self._seq += 1
        state = self.device.state(t_s=t_s + self._dt_s, seq=self._seq, step=step)
        self.last_state = state
        return scene, state


def _overrides(cls: Any, values: dict[str, float], what: str) -> Any:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise UserError(f"lever controller spec: unknown {what} field(s) {', '.join(unknown)}")
    return cls(**values)


def spec_fields(params: Any) -> dict[str, float]:
    """The fields of a CueParams or PowerLeverMap that differ from their defaults (for a spec)."""
    default = type(params)()
    return {
        f.name: getattr(params, f.name)
        for f in dataclasses.fields(params)
        if getattr(params, f.name) != getattr(default, f.name)
    }


def cue_params(spec: LeverControllerSpec) -> CueParams:
    return _overrides(CueParams, spec.cue_params, "cue_params")


def lever_map(spec: LeverControllerSpec) -> PowerLeverMap:
    return _overrides(PowerLeverMap, spec.lever_map, "lever_map")


def build_cues(spec: LeverControllerSpec) -> CueLogic:
    """The cue logic of a spec (alone: for an external device)."""
    return CueLogic(cue_params(spec), lever_map(spec))


def build_device(spec: LeverControllerSpec) -> SimLever:
    """The simulated lever of a spec: its hand, seed and initial position."""
    if spec.hand not in HANDS:
        raise UserError(f"unknown hand {spec.hand!r}: one of {', '.join(sorted(HANDS))}")
    return SimLever(hand=HANDS[spec.hand], seed=spec.seed, position0_m=spec.position0_m)


def build(spec: LeverControllerSpec, device: Device | None = None) -> LeverController:
    """The lever controller of a spec: its cue logic in front of `device` (default: the spec's
    simulated lever). The one factory: the host in-process and `cosim lever` both call it."""
    return LeverController(
        build_cues(spec),
        device if device is not None else build_device(spec),
        exchange_ticks=spec.exchange_ticks,
    )
