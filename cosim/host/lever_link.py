"""The host's lever link: the interface every link implements (`LeverLink`), the controller
called directly (`InProcessLink`), and the spec the host builds its lever controller from.

The bus links (`LockstepLink`, `RealtimeLink`) are in cosim/host/links.py.
"""

from typing import Any, Protocol

from cosim.contracts.messages import (
    Event,
    HapticScene,
    LeverIntent,
    LeverState,
    PowertrainState,
)
from cosim.contracts.spec import LeverControllerSpec
from cosim.host.scenario import Scenario
from lever.controller import LeverController, build, spec_fields
from lever.cues import CueParams
from lever.mapping import PowerLeverMap


class LeverLink(Protocol):
    def exchange(
        self,
        step: int,
        t_s: float,
        pt: PowertrainState | None,
        intent: LeverIntent | None,
        cues_on: bool = True,
    ) -> LeverState | None: ...

    def close(self) -> None: ...


class InProcessLink:
    """The lever controller called directly: no bus, no other process."""

    def __init__(self, controller: LeverController) -> None:
        self.controller = controller
        self.last_scene: HapticScene | None = None
        self.healthy = True

    def exchange(self, step, t_s, pt, intent, cues_on=True) -> LeverState:
        scene, state = self.controller.exchange(step, t_s, pt, intent, cues_on)
        self.last_scene = scene
        return state

    def pop_events(self) -> list[Event]:
        return []

    def stats(self) -> dict[str, Any]:
        return {"mode": "in-process"}

    def close(self) -> None:
        pass


def lever_spec(
    scenario: Scenario, cue_params: CueParams | None = None, lever_map: PowerLeverMap | None = None
) -> LeverControllerSpec:
    """The lever controller's spec of a scenario: its hand, seed, start and exchange rate, and
    the cue parameters and lever map that differ from the defaults. In-process the host builds
    the controller from it; in the bus modes it sends it to `cosim lever`, which builds the same."""
    return LeverControllerSpec(
        hand=scenario.hand,
        seed=scenario.seed,
        position0_m=scenario.lever_position0_m,
        exchange_ticks=scenario.exchange_ticks,
        cue_params=spec_fields(cue_params) if cue_params is not None else {},
        lever_map=spec_fields(lever_map) if lever_map is not None else {},
    )


def make_controller(
    scenario: Scenario, cue_params: CueParams | None = None, lever_map: PowerLeverMap | None = None
) -> LeverController:
    """The lever controller of a scenario (lever.controller.build of its spec)."""
    return build(lever_spec(scenario, cue_params, lever_map))
