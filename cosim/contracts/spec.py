"""What builds a lever controller (`lever.controller.build`), in-process and in `cosim lever`.

The host sends this one object to its `cosim lever` process (`--spec`, JSON), so the process
builds exactly the controller the host would build in-process: the same hand, seed, start,
exchange rate, cue parameters and lever map. `cue_params` and `lever_map` hold overrides of
the fields of `lever.cues.CueParams` and `lever.mapping.PowerLeverMap` (empty: their
defaults); an unknown field is refused by name when the controller is built.
"""

from __future__ import annotations

import msgspec

from cosim.contracts.clock import EXCHANGE_TICKS
from cosim.contracts.errors import UserError


class LeverControllerSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    hand: str = "a"
    """Hand model of the simulated device (a key of lever.human.HANDS)."""
    seed: int = 0
    """Seed of the simulated device's noise (sensor noise, hand tremor)."""
    position0_m: float = 0.0
    """Where the simulated lever starts (the scenario's initial lever position)."""
    exchange_ticks: int = EXCHANGE_TICKS
    """Ticks of the 10 kHz kernel an exchange step (the scenario's exchange rate)."""
    cue_params: dict[str, float] = msgspec.field(default_factory=dict)
    """Fields of lever.cues.CueParams that differ from its defaults."""
    lever_map: dict[str, float] = msgspec.field(default_factory=dict)
    """Fields of lever.mapping.PowerLeverMap that differ from its defaults."""


def encode_spec(spec: LeverControllerSpec) -> str:
    """The spec as one line of JSON (floats round-trip exactly)."""
    return msgspec.json.encode(spec).decode()


def decode_spec(text: str, where: str = "--spec") -> LeverControllerSpec:
    """A spec from JSON; a malformed one is a UserError naming `where` and the problem."""
    try:
        return msgspec.json.decode(text, type=LeverControllerSpec)
    except msgspec.DecodeError as exc:
        raise UserError(f"{where}: not a lever controller spec: {exc}") from None
