"""Whatever power the pilot sets, the autopilot never stalls the wing: random powers through a mission."""

from __future__ import annotations

import math
import random

import pytest

from aircraft.model import Aircraft
from aircraft.plan import DEFAULT_PLAN_WITH_LANDING

ALPHA_PEAK_RAD = 0.27  # the model's lift table peaks at 15.5 deg


def _fly(seed: int, lo_W: float, hi_W: float, t_max_s: float) -> dict:
    rng = random.Random(seed)
    ac = Aircraft(DEFAULT_PLAN_WITH_LANDING)
    p_W, t_next = 200e3, 0.0
    out = {"alpha_max": 0.0, "bank_max": 0.0}
    while ac.t_s < t_max_s and not ac.completed and not ac.crashed:
        if ac.t_s >= t_next:
            t_next = ac.t_s + rng.uniform(5.0, 60.0)
            p_W = 200e3 if ac.phase == "takeoff" else rng.uniform(lo_W, hi_W)
        ac.step(p_W)
        s = ac.sensors
        if not s.on_ground:
            out["alpha_max"] = max(out["alpha_max"], s.alpha_rad)
            out["bank_max"] = max(out["bank_max"], abs(s.phi_rad))
    out["ac"] = ac
    return out


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_enough_power_any_profile_flies_safely(seed: int) -> None:
    """Slow: a whole flight in JSBSim under a random power profile, per seed."""
    r = _fly(seed, 60e3, 200e3, 600.0)
    assert not r["ac"].crashed
    assert r["alpha_max"] < ALPHA_PEAK_RAD
    assert r["bank_max"] < math.radians(35.0)


@pytest.mark.slow
def test_regenerating_in_the_climb_glides_down_without_stalling() -> None:
    # the pilot regenerates 20-40 kW from the climb on: no way to stay up, but no stall either
    """Slow: flies JSBSim through a climb and the glide that follows."""
    r = _fly(2, -40e3, -20e3, 600.0)
    assert r["ac"].crashed  # it reaches the ground (a wheel after take-off): flagged
    assert r["alpha_max"] < ALPHA_PEAK_RAD
