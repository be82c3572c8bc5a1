"""Landing (optional last phase): glide path, flare, touchdown on runway 32 and roll-out to a stop."""

from __future__ import annotations

import math

import pytest

from aircraft.airfields import LJMB
from aircraft.model import Aircraft

PLAN = [
    {"phase": "takeoff"},
    {"phase": "climb", "altitude_m": 900.0, "cas_m_s": 50.0, "heading_deg": 326.0},
    {"phase": "cruise", "waypoints": [[-6000.0, 6000.0], [6000.0, -6000.0]], "duration_s": 330.0},
    {"phase": "approach", "to": "FINAL32", "altitude_m": 560.0, "cas_m_s": 45.0},
    {"phase": "landing"},
]
POWER_W = {"takeoff": 200e3, "climb": 150e3, "cruise": 80e3, "approach": 30e3, "landing": 30e3}


@pytest.fixture(scope="module")
def landed() -> Aircraft:
    ac = Aircraft(PLAN)
    while ac.t_s < 1500.0 and not ac.completed:
        ac.step(POWER_W[ac.phase])
    return ac


@pytest.mark.slow
def test_lands_on_the_runway_and_stops(landed: Aircraft) -> None:
    """Slow: its module fixture flies JSBSim from the approach to a stop on the runway."""
    ac = landed
    assert ac.completed and ac.phases_reached[-1] == "landing"
    td = ac.touchdown
    assert td is not None and td.on_runway
    assert td.sink_m_s < 2.5  # a firm but normal touchdown (CS-23 gear is designed for ~3 m/s)
    assert td.pitch_rad > 0.0  # main wheels first
    assert 30.8 < td.cas_m_s < 50.0  # above the full-flap stall, not floating fast
    assert ac.sensors.on_ground and ac.sensors.ground_speed_m_s < 3.0
    assert not ac.crashed
    # stopped on the runway, near the centreline
    rw = LJMB.runway_named("32")
    s = ac.sensors
    dx, dy = s.east_m - rw.threshold_east_m, s.north_m - rw.threshold_north_m
    along = dx * math.sin(rw.heading_rad) + dy * math.cos(rw.heading_rad)
    cross = dx * math.cos(rw.heading_rad) - dy * math.sin(rw.heading_rad)
    assert 0.0 < along < rw.length_m and abs(cross) < 5.0


def test_landing_must_be_last() -> None:
    from aircraft.plan import FlightPlan
    from cosim.contracts.errors import UserError

    with pytest.raises(UserError, match=r"phases\[1\]\.phase: a landing must be the last phase"):
        FlightPlan.from_dicts(
            [{"phase": "takeoff"}, {"phase": "landing"}, {"phase": "cruise", "duration_s": 5}]
        )
