"""A whole mission with real JSBSim: the default plan flown at the default mission's powers, every phase in order."""

from __future__ import annotations

import math

import pytest

from aircraft.airfields import LJMB
from aircraft.model import Aircraft
from aircraft.plan import DEFAULT_PLAN


def demand_W(ac: Aircraft, t_phase_s: float) -> float:
    """The default mission's profile (cosim/scenarios/default.toml) as shaft power."""
    ph = ac.phase
    if ph == "takeoff":
        return 200e3
    if ph == "climb":
        return 150e3
    if ph == "cruise":
        return (
            80e3
            if t_phase_s < 300
            else 60e3
            if t_phase_s < 420
            else 190e3
            if t_phase_s < 780
            else 50e3
        )
    if ph == "descent":
        return -30e3
    return 30e3


@pytest.fixture(scope="module")
def mission() -> dict:
    ac = Aircraft(DEFAULT_PLAN)
    rec = {"cas_min": math.inf, "bank_max": 0.0, "dist_max": 0.0, "agl_min_air": math.inf}
    rec["regen_J"] = 0.0
    rec["descent_h0"] = None
    phase, t0 = ac.phase, 0.0
    while ac.t_s < 2400.0 and not ac.completed:
        if ac.phase != phase:
            phase, t0 = ac.phase, ac.t_s
            if phase == "descent":
                rec["descent_h0"] = ac.sensors.alt_m
            if phase == "approach":
                rec["descent_h1"] = ac.sensors.alt_m
        ac.step(demand_W(ac, ac.t_s - t0))
        s = ac.sensors
        rec["regen_J"] += ac.regen_power_W * ac.dt_s
        if ac.phase != "takeoff":
            rec["cas_min"] = min(rec["cas_min"], s.cas_m_s)
            rec["bank_max"] = max(rec["bank_max"], abs(s.phi_rad))
            rec["agl_min_air"] = min(rec["agl_min_air"], s.agl_m)
        rec["dist_max"] = max(rec["dist_max"], math.hypot(s.east_m, s.north_m))
    rec["ac"] = ac
    return rec


@pytest.mark.slow
def test_every_phase_in_order_and_completed(mission: dict) -> None:
    """Slow: its module fixture flies the whole mission in JSBSim (once for the module's tests)."""
    ac = mission["ac"]
    assert ac.phases_reached == DEFAULT_PLAN.names
    assert ac.completed
    assert 20 * 60 <= ac.t_s <= 30 * 60  # the default mission lasts 20-30 simulated minutes


@pytest.mark.slow
def test_never_near_the_stall_nor_steep_bank(mission: dict) -> None:
    # the model's 1-g stall: 36.4 m/s CAS clean, 32.8 with half flap (CL_max 1.50 / 1.85)
    """Slow: its module fixture flies the whole mission in JSBSim (once for the module's tests)."""
    assert mission["cas_min"] > 32.8 * 1.05
    assert mission["bank_max"] < math.radians(35.0)
    assert mission["agl_min_air"] > 100.0


@pytest.mark.slow
def test_stays_around_the_airfield(mission: dict) -> None:
    """Slow: its module fixture flies the whole mission in JSBSim (once for the module's tests)."""
    assert mission["dist_max"] < 25_000.0
    ac = mission["ac"]
    tx, ty = LJMB.points["FINAL32"]
    s = ac.sensors
    assert math.hypot(s.east_m - tx, s.north_m - ty) < 700.0


@pytest.mark.slow
def test_descent_regenerates_and_loses_height(mission: dict) -> None:
    """Slow: its module fixture flies the whole mission in JSBSim (once for the module's tests)."""
    assert mission["descent_h0"] - mission["descent_h1"] > 600.0
    assert mission["regen_J"] > 30e3 * 60.0  # at least a minute at 30 kW


@pytest.mark.slow
def test_no_ground_contact_in_flight(mission: dict) -> None:
    """Slow: its module fixture flies the whole mission in JSBSim (once for the module's tests)."""
    assert not mission["ac"].crashed
