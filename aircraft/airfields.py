"""Airfields the aircraft starts from, and the local east-north-up (ENU) frame around them.

The ENU frame is a local tangent plane at the airfield reference point (ARP): x east, y north,
metres, with the height measured from the airfield's model ground level (JSBSim's terrain is
flat at that elevation). The conversion uses the WGS-84 radii of curvature at the ARP, which is
accurate to well under a metre per kilometre within the tens of kilometres a mission covers.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

from cosim.contracts.errors import UserError, require

WGS84_A_M = 6_378_137.0
WGS84_E2 = 6.694_379_990_14e-3


@dataclass(frozen=True, slots=True)
class Runway:
    """One runway direction: where the take-off roll starts and which way it points."""

    name: str
    threshold_east_m: float
    """Threshold position in the airfield's ENU frame."""
    threshold_north_m: float
    heading_true_deg: float
    """True bearing of the runway centreline in this direction."""
    elevation_m: float
    """Threshold elevation above mean sea level."""
    length_m: float
    width_m: float = 45.0

    @property
    def heading_rad(self) -> float:
        return math.radians(self.heading_true_deg)

    @property
    def center_east_m(self) -> float:
        """The runway's midpoint (ENU), half its length down the centreline from the threshold."""
        return self.threshold_east_m + 0.5 * self.length_m * math.sin(self.heading_rad)

    @property
    def center_north_m(self) -> float:
        return self.threshold_north_m + 0.5 * self.length_m * math.cos(self.heading_rad)

    def __post_init__(self) -> None:
        require(
            0.0 <= self.heading_true_deg < 360.0,
            "heading_true_deg",
            self.heading_true_deg,
            "in [0, 360)",
        )
        require(self.length_m > 0.0, "length_m", self.length_m, "> 0")


@dataclass(frozen=True, slots=True)
class Airfield:
    icao: str
    name: str
    ref_lat_deg: float
    """Airfield reference point (ARP), WGS-84."""
    ref_lon_deg: float
    ground_elevation_m: float
    """Elevation of the model's flat ground, and the zero of the ENU frame's `up`."""
    runways: dict[str, Runway] = field(default_factory=dict)
    default_runway: str = ""
    points: dict[str, tuple[float, float]] = field(default_factory=dict)
    """Named points (east_m, north_m) in the ENU frame, e.g. a final-approach fix."""

    def __post_init__(self) -> None:
        require(-89.0 < self.ref_lat_deg < 89.0, "ref_lat_deg", self.ref_lat_deg, "in (-89, 89)")
        require(
            -180.0 <= self.ref_lon_deg <= 180.0, "ref_lon_deg", self.ref_lon_deg, "in [-180, 180]"
        )
        require(
            -500.0 < self.ground_elevation_m < 6000.0,
            "ground_elevation_m",
            self.ground_elevation_m,
            "in (-500, 6000) m",
        )
        require(
            self.default_runway in self.runways,
            "default_runway",
            self.default_runway,
            f"one of {sorted(self.runways)}",
        )

    @property
    def runway(self) -> Runway:
        """The default (take-off) runway."""
        return self.runways[self.default_runway]

    def runway_named(self, name: str | None) -> Runway:
        key = self.default_runway if name is None else str(name)
        if key not in self.runways:
            raise UserError(
                f"airfield {self.icao} has no runway {key!r} (runways: {', '.join(sorted(self.runways))})"
            )
        return self.runways[key]

    def _radii_m(self) -> tuple[float, float]:
        return _radii_m(self.ref_lat_deg)

    def enu_m(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(east_m, north_m) of a WGS-84 position."""
        m, n_cos = self._radii_m()
        dlon = (lon_deg - self.ref_lon_deg + 180.0) % 360.0 - 180.0
        return math.radians(dlon) * n_cos, math.radians(lat_deg - self.ref_lat_deg) * m

    def geodetic_deg(self, east_m: float, north_m: float) -> tuple[float, float]:
        """(lat_deg, lon_deg) of a point of the ENU frame."""
        m, n_cos = self._radii_m()
        return self.ref_lat_deg + math.degrees(north_m / m), self.ref_lon_deg + math.degrees(
            east_m / n_cos
        )


@functools.lru_cache(maxsize=64)
def _radii_m(lat_deg: float) -> tuple[float, float]:
    """(meridian radius, prime-vertical radius x cos(lat)) of WGS-84 at `lat_deg`, metres."""
    phi = math.radians(lat_deg)
    s2 = math.sin(phi) ** 2
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s2)  # prime vertical
    m = WGS84_A_M * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5  # meridian
    return m, n * math.cos(phi)


def _dms(d: float, m: float, s: float) -> float:
    return d + m / 60.0 + s / 3600.0


def _along(bearing_deg: float, dist_m: float) -> tuple[float, float]:
    b = math.radians(bearing_deg)
    return dist_m * math.sin(b), dist_m * math.cos(b)


# Maribor Edvard Rusjan airport (LJMB), the aerodrome's published technical data
# (maribor-airport.si, "Technical data"): ARP 46 28 47.50 N 015 41 10.07 E (WGS-84); runway 14/32,
# 2500 m x 45 m asphalt; RWY 32 true bearing 326.12 deg, threshold elevation 261.0 m; RWY 14 true
# bearing 146.10 deg, threshold elevation 266.8 m. ASSUMPTION: the ARP is at the runway midpoint
# (the usual siting of an ARP on a single-runway aerodrome), so each threshold lies 1250 m from it
# along the centreline. The model's flat ground is at the RWY 32 threshold elevation.
_LJMB_LEN_M = 2500.0
_t32 = _along(146.10, _LJMB_LEN_M / 2)  # RWY 32 threshold: the south-east end
_t14 = _along(326.12, _LJMB_LEN_M / 2)  # RWY 14 threshold: the north-west end
_final32 = _along(146.10, _LJMB_LEN_M / 2 + 5000.0)  # 5 km final of RWY 32

LJMB = Airfield(
    icao="LJMB",
    name="Maribor Edvard Rusjan",
    ref_lat_deg=_dms(46, 28, 47.50),
    ref_lon_deg=_dms(15, 41, 10.07),
    ground_elevation_m=261.0,
    runways={
        "32": Runway("32", _t32[0], _t32[1], 326.12, 261.0, _LJMB_LEN_M),
        "14": Runway("14", _t14[0], _t14[1], 146.10, 266.8, _LJMB_LEN_M),
    },
    default_runway="32",
    points={
        "ARP": (0.0, 0.0),
        "THR32": _t32,
        "THR14": _t14,
        "FINAL32": _final32,
    },
)

AIRFIELDS: dict[str, Airfield] = {"LJMB": LJMB}


def airfield(icao: str) -> Airfield:
    key = str(icao).upper()
    if key not in AIRFIELDS:
        raise UserError(f"unknown airfield {icao!r} (known: {', '.join(sorted(AIRFIELDS))})")
    return AIRFIELDS[key]
