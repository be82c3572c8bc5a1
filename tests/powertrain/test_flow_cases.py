"""Each power flow of the seed paper's Figure 2, (a)-(f), is reached and named, and the power
balance (losses included) closes to 0.1 % on every step on the way."""

from __future__ import annotations

import pytest

from powertrain.model import Powertrain

DT = 1.0 / 120.0


def run(
    check, pt: Powertrain, seconds: float, powerd_W: float, tas_m_s: float, on_ground: bool
) -> list[str]:
    cases = []
    for _ in range(round(seconds / DT)):
        residual = check(pt, DT, powerd_W, tas_m_s, on_ground)
        assert abs(residual) < 1e-3
        cases.append(pt.flow_case)
    return cases


# (case, initial SoC, demand W, airspeed m/s, on ground, what the flows must be)
CASES = [
    ("a", 0.75, 60e3, 55.0, False),  # SoC above target: the ICE carries the whole load
    ("b", 0.50, 50e3, 55.0, False),  # SoC below target: the ICE also charges the battery
    ("c", 0.95, 200e3, 30.0, True),  # take-off: the battery assists the ICE
    ("d", 0.95, 10e3, 0.0, True),  # taxi on a full battery: the ICE is stopped
    ("e", 0.50, -20e3, 60.0, False),  # regeneration and ICE charging together
    ("f", 0.95, -20e3, 60.0, False),  # regeneration alone on a full-ish battery
]


@pytest.mark.parametrize(("case", "soc0", "powerd_W", "tas_m_s", "on_ground"), CASES)
def test_case_reached_and_named(step_checked, case, soc0, powerd_W, tas_m_s, on_ground):
    pt = Powertrain(soc0_norm=soc0)
    cases = run(step_checked, pt, 20.0, powerd_W, tas_m_s, on_ground)
    assert cases[-1] == case
    s = pt.state(20.0)
    eps = pt.p.flow_eps_W
    gen, bat, mot = s.generator_power_W, s.battery_power_W, s.motor_power_W
    # the flows themselves, as Figure 2 draws them
    expected = {
        "a": gen > eps and abs(bat) <= eps and mot > eps,
        "b": gen > eps and bat < -eps and mot > eps,
        "c": gen > eps and bat > eps and mot > eps,
        "d": gen <= eps and bat > eps and mot > eps,
        "e": gen > eps and bat < -eps and mot < -eps,
        "f": gen <= eps and bat < -eps and mot < -eps,
    }
    assert expected[case]
    assert s.flow_case == case
    assert s.regenerating == (case in "ef")
    assert s.charging == (case in "bef")


def test_idle_on_ground_is_no_case(step_checked):
    pt = Powertrain(soc0_norm=0.95)
    cases = run(step_checked, pt, 5.0, 0.0, 0.0, True)
    assert set(cases) == {""}
    assert pt.state(5.0).flow_case == ""


def test_one_mission_visits_every_case(step_checked):
    """A taxi, take-off, climb, cruise, descent with regeneration: all six cases appear."""
    pt = Powertrain(soc0_norm=0.95)
    seen: set[str] = set()
    for seconds, pd, tas, gnd in [
        (30, 10e3, 0.0, True),  # d
        (60, 200e3, 30.0, True),  # c
        (900, 150e3, 45.0, False),  # c, SoC falls below the target
        (120, 60e3, 60.0, False),  # b
        (60, -10e3, 60.0, False),  # e (below the cells' charge rating: the ICE adds charge)
    ]:
        seen.update(run(step_checked, pt, seconds, pd, tas, gnd))
    pt2 = Powertrain(soc0_norm=0.75)
    seen.update(run(step_checked, pt2, 30, 50e3, 55.0, False))  # a
    seen.update(run(step_checked, pt2, 30, -25e3, 60.0, False))  # f (SoC above target)
    assert {"a", "b", "c", "d", "e", "f"} <= seen
