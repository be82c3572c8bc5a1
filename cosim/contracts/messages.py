"""Every message on the bus: one type per key, versioned, validated at the edge.

Encoding: JSON objects (UTF-8), decoded with msgspec into these frozen structs, so that a
device on a microcontroller (zenoh-pico) can produce and parse them with a small JSON library.
Every message carries `schema` (the version of its type), `seq` (the publisher's counter, +1 a
message, for loss and reordering) and `t_s` (simulation time in seconds, `tick / 10_000`).

SI units throughout, the unit in the field name. Lever position 0 m is the idle (aft) stop,
+ towards full power; forces are + towards full power, as felt at the handle.

`decode(key_kind, payload)` never raises anything but `DecodeError`, which carries the reason.
docs/bus.md lists every key with its type, rate and publisher; docs/lever-protocol.md is the
device-facing subset.
"""

from __future__ import annotations

import math
from typing import Any, Literal, TypeVar

import msgspec

from cosim.contracts.units import STROKE_M

SCHEMA = 1
"""The schema version of every message type below; bump a type's default when it changes."""

BatStat = Literal["normal", "low", "empty"]
FlowCase = Literal["a", "b", "c", "d", "e", "f", ""]

FLOW_CASE_TEXT: dict[str, str] = {
    "a": "ICE+generator drive the motor",
    "b": "ICE+generator drive the motor and charge the battery",
    "c": "ICE+generator and battery drive the motor",
    "d": "battery alone drives the motor",
    "e": "regeneration; ICE+generator also charge the battery",
    "f": "regeneration alone charges the battery",
    "": "no power flow case (idle)",
}
"""The power-flow cases of the seed paper's Figure 2 (its captions, shortened); "" is none.
The powertrain classifies its state into one of them (powertrain.model.Powertrain.step)."""
FLOW_CASES: tuple[str, ...] = tuple(c for c in FLOW_CASE_TEXT if c)
"""The cases a to f (keys of `time_in_flow_case_s`)."""


class Msg(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    schema: int = SCHEMA
    seq: int = 0
    t_s: float = 0.0


class PowertrainState(Msg, frozen=True, kw_only=True):
    """Published by the host at the exchange rate (100 Hz): the powertrain after its step."""

    powerd_W: float
    """Power demanded by the lever at the propeller shaft (negative: regeneration demanded)."""
    powera_W: float
    """Shaft power available now: what the motor could deliver from ICE+generator and battery."""
    power_shaft_W: float
    """Shaft power actually delivered to the propeller (negative: regenerated)."""
    ice_power_W: float
    """ICE brake power."""
    generator_power_W: float
    """Generator electrical output to the DC bus."""
    battery_power_W: float
    """Battery terminal power, + discharging, - charging."""
    motor_power_W: float
    """Inverter DC input, + motoring, - regenerating."""
    ice_available_W: float
    """Electrical power ICE+generator can give the DC bus now (0 when failed or out of fuel)."""
    soc_norm: float
    bat_stat: BatStat
    charging: bool
    regenerating: bool
    flow_case: FlowCase
    """The paper's Figure 2 case (a)-(f), or "" when none applies (e.g. idle on the ground)."""
    fuel_kg: float
    battery_temp_K: float
    failures: tuple[str, ...] = ()
    """Active failures: "ice", "generator", "battery_string", "motor_derate"."""
    fuel_used_kg: float = 0.0
    """Fuel burned since the start of the run."""
    battery_energy_J: float = 0.0
    """Energy stored in the connected strings (OCV integral above SoC 0)."""
    losses_W: float = 0.0
    """All losses of the last step: ICE, generator, motor+inverter, battery."""
    regen_available_W: float = 0.0
    """Shaft power the windmilling propeller could regenerate now (0 on the ground)."""


class AircraftState(Msg, frozen=True, kw_only=True):
    """Published by the host at 30 Hz: where the aircraft is and how it flies.

    Frame: local east-north-up (ENU) at the airfield reference point, metres; attitude as
    roll, pitch, heading (rad), heading from north, clockwise.
    """

    east_m: float
    north_m: float
    up_m: float
    lat_deg: float
    lon_deg: float
    roll_rad: float
    pitch_rad: float
    heading_rad: float
    tas_m_s: float
    cas_m_s: float
    climb_m_s: float
    on_ground: bool
    phase: str
    """The mission phase the autopilot is flying (e.g. "takeoff", "climb", "cruise")."""


class LeverIntent(Msg, frozen=True, kw_only=True):
    """The pilot's intended lever position, for a simulated hand (scripted pilot or web slider)."""

    position_m: float
    source: str = "pilot"
    """Who sets it: "pilot" (scripted), "web" (virtual lever), "experiment"."""


class LeverState(Msg, frozen=True, kw_only=True):
    """Published by the lever device (simulated or real) at 100-1000 Hz."""

    position_m: float
    velocity_m_s: float
    force_meas_N: float
    """Force measured at the handle (the pilot's hand on the lever)."""
    force_ref_N: float
    """Force the haptic patterns ask for (the reference of the force control)."""
    motor_force_N: float
    faults: int = 0
    """Bit mask of device faults (see lever.faults / docs/lever-protocol.md); 0 = healthy."""
    step: int = -1
    """Lockstep: the exchange step this state answers; -1 in real time."""


class Friction(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Karnopp friction with a virtual spring in the stuck state (seed paper, Eqs. 2-3).

    The defaults of the four patterns are the seed paper's experimental set (section 3: F_c
    10 N, F_s 10.2 N, delta_v 5 mm/s, K_vs 10 N/mm; F_b_max 10 N, w_b 4 mm; F_g_max 10 N, w_g
    4 mm), written here once: the cue logic and the kernel read them from `PAPER_FRICTION`,
    `PAPER_BUMP` and `PAPER_GRAININESS`."""

    coulomb_N: float = 10.0
    stiction_N: float = 10.2
    viscous_N_s_m: float = 0.0
    stuck_band_m_s: float = 0.005
    spring_N_m: float = 10_000.0


class Bump(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Gaussian bump by the lateral force field (seed paper, Eq. 8)."""

    center_m: float = 0.075
    width_m: float = 0.004
    max_N: float = 10.0


class Graininess(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Biased sinusoidal grain (seed paper, Eq. 9), active where start_m <= x <= end_m."""

    max_N: float = 10.0
    width_m: float = 0.004
    start_m: float = 0.0
    end_m: float = STROKE_M


class ReturnForce(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Constant return force towards idle, active for x >= onset_m (0: the whole stroke)."""

    force_N: float = 10.0
    onset_m: float = 0.0


PAPER_FRICTION = Friction()
PAPER_BUMP = Bump()
PAPER_GRAININESS = Graininess()
"""The seed paper's pattern parameters (section 3), the one place they are written."""


class HapticScene(Msg, frozen=True, kw_only=True):
    """The pattern set a lever device renders, sent by the cue logic at 20-100 Hz.

    Absent patterns are off. The device sums the patterns and ramps every change of level at a
    bounded rate (docs/lever-protocol.md); it never receives a force reference.
    """

    friction: Friction | None = None
    bumps: tuple[Bump, ...] = ()
    graininess: Graininess | None = None
    return_force: ReturnForce | None = None
    cues: tuple[str, ...] = ()
    """Names of the cue rules that produced this scene (for display and recording)."""


class Command(Msg, frozen=True, kw_only=True):
    """Run control (web view, experiment runner, tests): published on cmd/<name>."""

    name: str
    """"start", "pause", "resume", "reset", "speed", "fail", "repair", "cues", "scenario"."""
    value: str = ""
    """Argument: failure name, speed factor, "on"/"off", scenario name."""


class LeverStep(Msg, frozen=True, kw_only=True):
    """Lockstep: the host asks the lever controller to run exchange step `step` (host/step).

    `t_s` is the step's simulation time; the lever answers with a LeverReply for the same step.
    A repeated request (same step) is answered again from the lever's cache.
    """

    step: int
    powertrain: PowertrainState
    intent: LeverIntent | None = None
    cues_on: bool = True


class LeverReply(Msg, frozen=True, kw_only=True):
    """Lockstep: the lever controller's answer to LeverStep `step` (lever/reply).

    `scene` and `state` are exactly what the in-process LeverController returns for that step.
    """

    step: int
    scene: HapticScene
    state: LeverState


class ObserverFrame(Msg, frozen=True, kw_only=True):
    """What an observer of a run (the web view) needs, in one message (host/observer).

    The host puts one at each run's start, on a 30 Hz grid of simulated time and whenever the
    power-flow case, the failures or the active cues change (then also the step before the
    change, so a time per flow case or cue summed from the frames equals the sum over every
    step), with the step before any event it puts; while paused, 5 a wall second
    (cosim/host/observer_frames.py). Each part is the host's newest at `t_s`, with its own
    `seq` and `t_s`: the aircraft, the powertrain, the intent (the one flown: the pilot's or
    the web's; with an external pilot, the newest another session put on lever/intent in the
    last second, e.g. a device's stand-in hand), and the lever's newest state and scene as
    the host read them, flown or not (None before the first). `run`: the host's run number (1, then +1 at each
    reset; a `start` event's value). `host_reads`, about once a wall second: (key, received,
    rejected) of the lever's keys the host read (lever/state and lever/scene in real time,
    lever/reply in lockstep, lever/intent), the rest of the time empty.
    """

    run: int = 0
    aircraft: AircraftState
    powertrain: PowertrainState
    intent: LeverIntent | None = None
    state: LeverState | None = None
    scene: HapticScene | None = None
    host_reads: tuple[tuple[str, int, int], ...] = ()


class Event(Msg, frozen=True, kw_only=True):
    """Something the host flags and records (host/events): fail-safe, failures, run control."""

    kind: str
    """E.g. "lever_lost", "lever_back", "failsafe_ramp", "failsafe_safe", "failure", "repair"."""
    detail: str = ""
    value: float = 0.0
    """A figure that goes with the event (e.g. the held power demand in W); for "start", the
    host's run number (1, then +1 at each reset: ObserverFrame.run; an observer drops the
    frames of an older run, a reset's old frames read after its start)."""


class DeviceInfo(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Answer of a lever device to the info query."""

    schema: int = SCHEMA
    device_id: str
    kind: str
    """"sim" or a builder's name for the hardware."""
    stroke_m: float
    force_limit_N: float
    force_peak_N: float
    state_rate_Hz: float
    control_rate_Hz: float
    patterns: tuple[str, ...] = ("friction", "bump", "graininess", "return_force")
    max_bumps: int = 4
    scene_timeout_s: float = 0.1


class LeverPresence(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Answer of the host to the lever-presence query (host/lever_held): whether a lever
    controller holds `alive/lever` as the host sees it. Every controller of a run links to its
    host, so the host's answer holds where a controller's own liveliness query does not reach
    (peers do not forward for each other: `cosim lever`'s look for a second controller)."""

    schema: int = SCHEMA
    held: bool


S = TypeVar("S", bound=msgspec.Struct)
"""A message type: decode(kind, payload) returns a `kind`."""


class DecodeError(Exception):
    """A payload that is not a valid message of the expected type; str() gives the reason."""


_decoders: dict[type, msgspec.json.Decoder] = {}
_encoder = msgspec.json.Encoder()


def encode(msg: msgspec.Struct) -> bytes:
    return _encoder.encode(msg)


_checkers: dict[type, Any] = {}
_types: list[type] = []
"""Every struct type a generated check refers to, by index (two types may share a name)."""


def _type_index(cls: type) -> int:
    if cls not in _types:
        _types.append(cls)
    return _types.index(cls)


def _float_expr(var: str, t: Any) -> str | None:
    """A Python expression true when every float in `var` (of msgspec type `t`) is finite;
    None when the type holds no float."""
    mi = msgspec.inspect
    if isinstance(t, mi.FloatType):
        return f"({var} - {var} == 0.0)"  # 0.0 for a finite number, NaN for inf and NaN
    if isinstance(t, mi.StructType):
        _checker(t.cls)
        return f"_checkers[_types[{_type_index(t.cls)}]]({var})"
    if isinstance(t, mi.UnionType):
        inner = [x for x in t.types if not isinstance(x, mi.NoneType)]
        if len(inner) == 1:
            e = _float_expr(var, inner[0])
            return None if e is None else f"({var} is None or {e})"
        return f"_finite({var})"
    if isinstance(t, mi.VarTupleType | mi.ListType):
        e = _float_expr("x", t.item_type)
        return None if e is None else f"all({e} for x in {var})"
    if isinstance(t, mi.TupleType):
        return f"_finite({var})"
    return None


def _checker(cls: type) -> Any:
    """A function of one message of `cls`: are all its floats finite? Generated once a type,
    straight-line code: 0.5 us for a LeverStep where the generic walk `_finite` takes 8-9 us
    (measured on this machine)."""
    chk = _checkers.get(cls)
    if chk is None:
        _checkers[cls] = _finite  # a placeholder while the fields are walked
        info = msgspec.inspect.type_info(cls)
        assert isinstance(info, msgspec.inspect.StructType)
        exprs = [e for f in info.fields if (e := _float_expr(f"o.{f.name}", f.type)) is not None]
        src = f"def check(o):\n    return {' and '.join(exprs) or 'True'}\n"
        scope: dict[str, Any] = {"_checkers": _checkers, "_types": _types, "_finite": _finite}
        exec(compile(src, f"<finite check of {cls.__name__}>", "exec"), scope)
        chk = _checkers[cls] = scope["check"]
    return chk


def _finite(obj: Any) -> bool:
    """Every float in `obj` (nested structs and tuples included) is finite (the generic walk)."""
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, msgspec.Struct):
        return all(_finite(getattr(obj, f)) for f in obj.__struct_fields__)
    if isinstance(obj, tuple | list):
        return all(_finite(x) for x in obj)
    return True


def decode(kind: type[S], payload: bytes | bytearray | memoryview) -> S:
    """Decode and validate a payload as `kind`; raise DecodeError with the reason otherwise.

    Rejects wrong JSON, unknown or missing fields, wrong types, a schema version other than
    SCHEMA, and non-finite numbers (NaN and inf cannot come out of JSON, but a codec may allow them).
    """
    dec = _decoders.get(kind)
    if dec is None:
        dec = _decoders[kind] = msgspec.json.Decoder(kind)
    try:
        msg = dec.decode(bytes(payload))
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise DecodeError(str(exc)) from None
    except Exception as exc:  # pragma: no cover - defensive: any codec surprise is a rejection
        raise DecodeError(f"{type(exc).__name__}: {exc}") from None
    if msg.schema != SCHEMA:  # every Msg has one, DeviceInfo too
        raise DecodeError(f"schema {msg.schema} not supported (this build speaks {SCHEMA})")
    if not _checker(kind)(msg):
        raise DecodeError("non-finite number")
    return msg
