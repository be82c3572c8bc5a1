"""The host's lever link: the interface every link implements (`LeverLink`), the controller
called directly (`InProcessLink`), and the spec the host builds its lever controller from.

The bus links (`LockstepLink`, `RealtimeLink`) are in cosim/host/links.py.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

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

if TYPE_CHECKING:  # an in-process run loads no bus code (cosim.host.mission)
    from cosim.bus import Bus


class LeverLink(Protocol):
    """What the host needs of a lever link, in-process or over the bus.

    `exchange` is one exchange step; `None` means the lever is lost (the host's fail-safe
    takes over). `last_scene` is the scene of the last exchange; `healthy` whether the lever
    answers; `lost_count` how often it was lost; `pop_events` the link's events since the last
    call; `pump` reads what waits for the link while the host is paused; `bus` the link's own
    bus (None: none, or the host's); `newest_state` the newest lever state the link read,
    flown or not (a state it judged stale or out of its stroke too: what an observer is shown).
    """

    @property
    def last_scene(self) -> HapticScene | None: ...

    @property
    def newest_state(self) -> LeverState | None: ...

    @property
    def healthy(self) -> bool: ...

    @property
    def lost_count(self) -> int: ...

    @property
    def bus(self) -> Bus | None: ...

    def exchange(
        self,
        step: int,
        t_s: float,
        pt: PowertrainState | None,
        intent: LeverIntent | None,
        cues_on: bool = True,
    ) -> LeverState | None: ...

    def pop_events(self) -> list[Event]: ...

    def stats(self) -> dict[str, Any]: ...

    def pump(self) -> None: ...

    def close(self) -> None: ...


class InProcessLink:
    """The lever controller called directly: no bus, no other process."""

    bus: Bus | None = None
    lost_count = 0
    healthy = True

    def __init__(self, controller: LeverController) -> None:
        self.controller = controller
        self.last_scene: HapticScene | None = None
        self.newest_state: LeverState | None = None

    def exchange(
        self,
        step: int,
        t_s: float,
        pt: PowertrainState | None,
        intent: LeverIntent | None,
        cues_on: bool = True,
    ) -> LeverState:
        scene, state = self.controller.exchange(step, t_s, pt, intent, cues_on)
        self.last_scene, self.newest_state = scene, state
        return state

    def pop_events(self) -> list[Event]:
        return []

    def stats(self) -> dict[str, Any]:
        return {"mode": "in-process"}

    def pump(self) -> None:
        pass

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
