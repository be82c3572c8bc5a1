"""The one key table: every bus key of a run, relative to `flightdeck/<run>/`, and its message
type. The bus (`cosim.bus`), the web view, the recording and the host derive their keys and
types from here (docs/bus.md lists rates and publishers).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from cosim.contracts.errors import require
from cosim.contracts.messages import (
    AircraftState,
    Command,
    DeviceInfo,
    Event,
    HapticScene,
    LeverIntent,
    LeverPresence,
    LeverReply,
    LeverState,
    LeverStep,
    ObserverFrame,
    PowertrainState,
)

ROOT = "flightdeck"
"""Every key lives under `flightdeck/<run>/`."""

POWERTRAIN = "host/powertrain"
AIRCRAFT = "host/aircraft"
EVENTS = "host/events"
OBSERVER = "host/observer"
"""The host's frames for observers (ObserverFrame): the run's streams, decimated, in one."""
LEVER_HELD = "host/lever_held"
"""The host's queryable: is alive/lever held, as the host sees it (LeverPresence)."""
STEP = "host/step"
"""Lockstep requests from the host to the lever controller (LeverStep)."""
REPLY = "lever/reply"
"""Lockstep answers from the lever controller to the host (LeverReply)."""
INTENT = "lever/intent"
SCENE = "lever/scene"
STATE = "lever/state"
INFO = "lever/info"
"""The device's queryable (DeviceInfo)."""
CMD = "cmd/*"
"""Run control: cmd/<name> (Command)."""
COMMANDS: tuple[str, ...] = (
    "start", "pause", "resume", "reset", "speed", "fail", "repair", "cues", "scenario",
)  # fmt: skip
"""The command names a host knows (cmd/<name>); any other name is counted and refused, and a
recording holds a channel for these only (issue 15: 20,000 names made 16,900 channels)."""
ALIVE = "alive/*"
"""Liveliness tokens alive/<who>: no payload."""

KEY_TYPES: dict[str, type] = {
    POWERTRAIN: PowertrainState,
    AIRCRAFT: AircraftState,
    EVENTS: Event,
    OBSERVER: ObserverFrame,
    LEVER_HELD: LeverPresence,
    STEP: LeverStep,
    REPLY: LeverReply,
    INTENT: LeverIntent,
    SCENE: HapticScene,
    STATE: LeverState,
    INFO: DeviceInfo,
    CMD: Command,
}
"""Relative key -> message type: the one table."""

OBSERVED: tuple[str, ...] = (POWERTRAIN, AIRCRAFT, STATE, SCENE, INTENT, EVENTS)
"""The run's streams an observer (the web view) shows: a recording's, read back in a replay;
live, they come inside host/observer's frames (`LIVE_OBSERVED`)."""

LIVE_OBSERVED: tuple[str, ...] = (EVENTS, OBSERVER)
"""What a live observer of a run (the web view) subscribes to: the host's events (reliable)
and its frames (ObserverFrame), not the streams at their own rates."""

CARRIED: tuple[str, ...] = (SCENE, INTENT, POWERTRAIN, AIRCRAFT, STATE)
"""The streams an ObserverFrame carries (its fields scene, intent, powertrain, aircraft,
state), in the order an observer takes them (the scene and intent first: the powertrain's
cue times and the lever's plot read them)."""

PEERS: tuple[str, ...] = ("host", "lever", "device", "web")
"""Who holds a liveliness token alive/<who>."""

RUN_RE = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")
"""A run id."""


def relative(key: str) -> str:
    """`flightdeck/<run>/host/aircraft` -> `host/aircraft`; a relative key is returned as is."""
    parts = key.split("/")
    if len(parts) >= 3 and parts[0] == ROOT:
        return "/".join(parts[2:])
    return key


def type_of(key: str) -> type | None:
    """The message type of a key (absolute or relative; cmd/<name> of a known command name is
    a Command), or None: a key outside the table."""
    rel = relative(key)
    if rel not in KEY_TYPES:  # another prefix than flightdeck/<run>: the key's last two parts
        rel = "/".join(rel.split("/")[-2:])
    if rel.startswith("cmd/"):
        if rel[4:] not in COMMANDS:
            return None
        rel = CMD
    return KEY_TYPES.get(rel)


@dataclass(frozen=True, slots=True)
class Keys:
    """Every key of one run, absolute (`flightdeck/<run>/...`), from the table above."""

    prefix: str
    powertrain: str = field(init=False)
    aircraft: str = field(init=False)
    events: str = field(init=False)
    observer: str = field(init=False)
    lever_held: str = field(init=False)
    step: str = field(init=False)
    reply: str = field(init=False)
    intent: str = field(init=False)
    scene: str = field(init=False)
    state: str = field(init=False)
    info: str = field(init=False)
    cmd_all: str = field(init=False)
    alive_all: str = field(init=False)

    def __post_init__(self) -> None:
        p = self.prefix
        for name, rel in (
            ("powertrain", POWERTRAIN),
            ("aircraft", AIRCRAFT),
            ("events", EVENTS),
            ("observer", OBSERVER),
            ("lever_held", LEVER_HELD),
            ("step", STEP),
            ("reply", REPLY),
            ("intent", INTENT),
            ("scene", SCENE),
            ("state", STATE),
            ("info", INFO),
            ("cmd_all", CMD),
            ("alive_all", ALIVE),
        ):
            object.__setattr__(self, name, f"{p}/{rel}")

    def cmd(self, name: str) -> str:
        return f"{self.prefix}/cmd/{name}"

    def alive(self, who: str) -> str:
        """Liveliness token key of `who`: "host", "lever", "device" or "web"."""
        return f"{self.prefix}/alive/{who}"


def keys(run: str = "default") -> Keys:
    """The keys of run `run` (1-64 of [A-Za-z0-9_-])."""
    require(bool(RUN_RE.match(run)), "run", run, "1-64 of [A-Za-z0-9_-]")
    return Keys(f"{ROOT}/{run}")
