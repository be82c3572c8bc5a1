"""The flight plan: the mission's phases and their targets, built from plain dicts.

A scenario's `[[phases]]` tables become a `FlightPlan` with `FlightPlan.from_dicts(tables)`.
Each table names its `phase` and that phase's targets, SI units, altitudes above mean sea level:

| phase    | keys (default)                                                                      | done when |
|----------|-------------------------------------------------------------------------------------|-----------|
| takeoff  | runway ("32"), flaps_norm (0.5), rotate_cas_m_s (34), climbout_cas_m_s (40), until_agl_m (150) | height above ground >= until_agl_m |
| climb    | altitude_m, cas_m_s (50), heading_deg or waypoints                                  | within 15 m of altitude_m |
| cruise   | altitude_m (hold the entry altitude), heading_deg or waypoints, repeat (false), duration_s or distance_m | time/distance flown, or last waypoint reached |
| descent  | altitude_m, cas_m_s (55), heading_deg or waypoints, max_descent_m_s (8)             | within 15 m of altitude_m |
| approach | to (a named airfield point) or to_east_m + to_north_m, altitude_m, cas_m_s (45), flaps_norm (0.5), radius_m (600) | within radius_m of the point |
| landing  | runway (the take-off runway), glide_deg (3), aim_m (300), flaps_norm (1.0)           | stopped on the runway (last phase only) |

Waypoints are `[east_m, north_m]` pairs in the airfield's ENU frame (aircraft/airfields.py) or
names of the airfield's points ("ARP", "THR32", "FINAL32"). Without heading_deg or waypoints a
phase keeps the heading it starts with. The pilot's power is not part of the plan: it comes
from the lever through the powertrain.

Bad input (an unknown phase or key, a missing target, a value out of range) raises `UserError`
naming the phase by its index and the key.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from cosim.contracts.errors import UserError

PHASES = ("takeoff", "climb", "cruise", "descent", "approach", "landing")

Waypoint = tuple[float, float] | str


@dataclass(frozen=True, slots=True)
class Phase:
    """One phase of the plan. Fields unused by a phase's kind keep their defaults."""

    kind: str
    altitude_m: float | None = None
    """Target altitude above mean sea level (climb, descent, approach; cruise: None = hold)."""
    cas_m_s: float | None = None
    """Target calibrated airspeed (climb, descent, approach)."""
    heading_deg: float | None = None
    """True heading to fly; None with no waypoints = keep the heading at the phase's start."""
    waypoints: tuple[Waypoint, ...] = ()
    repeat: bool = False
    """Fly the waypoints round and round (cruise), until duration_s or distance_m."""
    duration_s: float | None = None
    distance_m: float | None = None
    runway: str | None = None
    flaps_norm: float = 0.0
    rotate_cas_m_s: float = 34.0
    climbout_cas_m_s: float = 40.0
    until_agl_m: float = 150.0
    max_descent_m_s: float = 8.0
    to: Waypoint | None = None
    """Approach: the point to reach."""
    radius_m: float = 600.0
    glide_deg: float = 3.0
    """Landing: the glide path to the aim point."""
    aim_m: float = 300.0
    """Landing: the aim point's distance past the threshold."""

    @property
    def name(self) -> str:
        return self.kind


_KEYS: dict[str, dict[str, Any]] = {
    "takeoff": {
        "runway": None,
        "flaps_norm": 0.5,
        "rotate_cas_m_s": 34.0,
        "climbout_cas_m_s": 40.0,
        "until_agl_m": 150.0,
    },
    "climb": {"altitude_m": None, "cas_m_s": 50.0, "heading_deg": None, "waypoints": ()},
    "cruise": {
        "altitude_m": None,
        "heading_deg": None,
        "waypoints": (),
        "repeat": False,
        "duration_s": None,
        "distance_m": None,
    },
    "descent": {
        "altitude_m": None,
        "cas_m_s": 55.0,
        "heading_deg": None,
        "waypoints": (),
        "max_descent_m_s": 8.0,
    },
    "approach": {
        "to": None,
        "to_east_m": None,
        "to_north_m": None,
        "altitude_m": None,
        "cas_m_s": 45.0,
        "flaps_norm": 0.5,
        "radius_m": 600.0,
    },
    "landing": {"runway": None, "glide_deg": 3.0, "aim_m": 300.0, "flaps_norm": 1.0},
}

# (low, high) of every numeric key
_RANGES: dict[str, tuple[float, float]] = {
    "altitude_m": (-400.0, 6000.0),
    "cas_m_s": (35.0, 95.0),
    "heading_deg": (0.0, 360.0),
    "duration_s": (1.0, 36_000.0),
    "distance_m": (1.0, 2_000_000.0),
    "flaps_norm": (0.0, 1.0),
    "rotate_cas_m_s": (25.0, 50.0),
    "climbout_cas_m_s": (30.0, 60.0),
    "until_agl_m": (10.0, 1000.0),
    "max_descent_m_s": (1.0, 15.0),
    "radius_m": (50.0, 20_000.0),
    "to_east_m": (-200_000.0, 200_000.0),
    "to_north_m": (-200_000.0, 200_000.0),
    "glide_deg": (2.0, 6.0),
    "aim_m": (0.0, 1500.0),
}


def _where(i: int, key: str | None = None) -> str:
    return f"flight plan phases[{i}]" + (f".{key}" if key else "")


def _number(i: int, key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise UserError(f"{_where(i, key)}: expected a number, got {v!r}")
    v = float(v)
    lo, hi = _RANGES[key]
    if not (math.isfinite(v) and lo <= v <= hi):
        raise UserError(f"{_where(i, key)} = {v:g}: must be in [{lo:g}, {hi:g}]")
    return v


def _waypoint(i: int, key: str, v: Any) -> Waypoint:
    if isinstance(v, str):
        return v
    if isinstance(v, Mapping) and set(v) == {"east_m", "north_m"}:
        v = (v["east_m"], v["north_m"])
    if isinstance(v, list | tuple) and len(v) == 2:
        e = _number(i, "to_east_m", v[0]) if not isinstance(v[0], bool) else None
        n = _number(i, "to_north_m", v[1]) if not isinstance(v[1], bool) else None
        if e is not None and n is not None:
            return (e, n)
    raise UserError(
        f"{_where(i, key)}: a waypoint is [east_m, north_m] or an airfield point name, got {v!r}"
    )


def phase_from_dict(i: int, table: Mapping[str, Any], extra_keys: Iterable[str] = ()) -> Phase:
    """One `[[phases]]` table -> Phase; `extra_keys` are ignored (other components' keys)."""
    if not isinstance(table, Mapping):
        raise UserError(f"{_where(i)}: expected a table, got {type(table).__name__}")
    kind = table.get("phase")
    if kind not in PHASES:
        raise UserError(f"{_where(i, 'phase')} = {kind!r}: must be one of {', '.join(PHASES)}")
    allowed = _KEYS[kind]
    extra = set(extra_keys)
    unknown = sorted(k for k in table if k != "phase" and k not in allowed and k not in extra)
    if unknown:
        raise UserError(
            f"{_where(i)} ({kind}): unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(allowed))}"
        )
    v: dict[str, Any] = {k: d for k, d in allowed.items() if k in Phase.__slots__}
    for k, val in table.items():
        if k == "phase" or k in extra:
            continue
        if k in _RANGES:
            v[k] = _number(i, k, val)
        elif k == "waypoints":
            if not isinstance(val, list | tuple) or not val:
                raise UserError(f"{_where(i, k)}: expected a non-empty list of waypoints")
            v[k] = tuple(_waypoint(i, k, w) for w in val)
        elif k == "repeat":
            if not isinstance(val, bool):
                raise UserError(f"{_where(i, k)}: expected true or false, got {val!r}")
            v[k] = val
        elif k == "runway":
            v[k] = str(val)
        elif k == "to":
            v[k] = _waypoint(i, k, val)
    if v.get("heading_deg") is not None:
        v["heading_deg"] = v["heading_deg"] % 360.0
    if v.get("heading_deg") is not None and v.get("waypoints"):
        raise UserError(f"{_where(i)} ({kind}): give heading_deg or waypoints, not both")
    if kind in ("climb", "descent", "approach") and v.get("altitude_m") is None:
        raise UserError(f"{_where(i, 'altitude_m')}: required for a {kind} phase")
    if kind == "cruise" and (
        v.get("duration_s") is None
        and v.get("distance_m") is None
        and (not v.get("waypoints") or v.get("repeat"))
    ):
        raise UserError(
            f"{_where(i)} (cruise): give duration_s or distance_m (or waypoints without repeat)"
        )
    if kind == "approach":
        te, tn = v.pop("to_east_m", None), v.pop("to_north_m", None)
        if (te is None) != (tn is None):
            raise UserError(f"{_where(i)} (approach): give both to_east_m and to_north_m")
        if te is not None:
            if v.get("to") is not None:
                raise UserError(
                    f"{_where(i)} (approach): give `to` or to_east_m/to_north_m, not both"
                )
            v["to"] = (te, tn)
        if v.get("to") is None:
            raise UserError(
                f"{_where(i, 'to')}: an approach needs the point to reach (`to` or to_east_m/to_north_m)"
            )
    else:
        v.pop("to_east_m", None)
        v.pop("to_north_m", None)
    return Phase(kind=kind, **v)


@dataclass(frozen=True, slots=True)
class FlightPlan:
    """The phases to fly, in order. The first must be a take-off (a runway start)."""

    phases: tuple[Phase, ...]

    def __post_init__(self) -> None:
        if not self.phases:
            raise UserError("flight plan: no phases")
        if self.phases[0].kind != "takeoff":
            raise UserError(
                f"flight plan phases[0]: the first phase must be a takeoff, got {self.phases[0].kind!r}"
            )
        for i, p in enumerate(self.phases[1:], start=1):
            if p.kind == "takeoff":
                raise UserError(f"{_where(i, 'phase')}: only the first phase can be a takeoff")
            if p.kind == "landing" and i != len(self.phases) - 1:
                raise UserError(f"{_where(i, 'phase')}: a landing must be the last phase")

    @classmethod
    def from_dicts(
        cls, tables: Iterable[Mapping[str, Any]], extra_keys: Iterable[str] = ()
    ) -> FlightPlan:
        """Build from the scenario's `[[phases]]` tables (keys in `extra_keys` are skipped)."""
        if isinstance(tables, Mapping | str):
            raise UserError("flight plan: expected a list of phase tables")
        extra = tuple(extra_keys)
        return cls(tuple(phase_from_dict(i, t, extra) for i, t in enumerate(tables)))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.kind for p in self.phases)


# The default mission's plan (about 28 simulated minutes at the default mission's powers:
# take-off ~200 kW, climb ~150 kW, cruise 50-190 kW, descent regenerating 30 kW, approach).
# Cruise: a 24 km x 24 km box around LJMB, flown round until 1020 s have passed (long enough
# for the default profile's high-power segment at 420 s and the recovery from 780 s).
DEFAULT_PLAN_DICTS: tuple[dict[str, Any], ...] = (
    {
        "phase": "takeoff",
        "runway": "32",
        "flaps_norm": 0.5,
        "rotate_cas_m_s": 34.0,
        "climbout_cas_m_s": 40.0,
        "until_agl_m": 150.0,
    },
    {"phase": "climb", "altitude_m": 1500.0, "cas_m_s": 50.0, "heading_deg": 326.0},
    {
        "phase": "cruise",
        "waypoints": [
            [-12_000.0, 12_000.0],
            [12_000.0, 12_000.0],
            [12_000.0, -12_000.0],
            [-12_000.0, -12_000.0],
        ],
        "repeat": True,
        "duration_s": 1020.0,
    },
    {"phase": "descent", "altitude_m": 700.0, "cas_m_s": 55.0, "waypoints": ["FINAL32"]},
    {
        "phase": "approach",
        "to": "FINAL32",
        "altitude_m": 600.0,
        "cas_m_s": 45.0,
        "flaps_norm": 0.5,
        "radius_m": 600.0,
    },
)

DEFAULT_PLAN = FlightPlan.from_dicts(DEFAULT_PLAN_DICTS)

# The same mission ending with a landing on runway 32 (the scripted pilot's approach power,
# about 30 kW, suits the 3 deg glide path with full flap); not the default, because a mission
# that ends at the approach point is what the other components expect by default.
DEFAULT_PLAN_WITH_LANDING_DICTS: tuple[dict[str, Any], ...] = (
    *DEFAULT_PLAN_DICTS,
    {"phase": "landing"},
)
DEFAULT_PLAN_WITH_LANDING = FlightPlan.from_dicts(DEFAULT_PLAN_WITH_LANDING_DICTS)
