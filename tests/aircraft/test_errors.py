"""Bad input gives a clear UserError naming what and where: a missing model, a bad plan, impossible starts."""

from __future__ import annotations

import dataclasses
import math

import pytest

from aircraft.airfields import LJMB, Airfield, airfield
from aircraft.model import Aircraft
from aircraft.plan import DEFAULT_PLAN_DICTS, FlightPlan
from cosim.contracts.errors import ParameterError, UserError


def test_missing_model_is_a_user_error(tmp_path) -> None:
    with pytest.raises(UserError, match="no JSBSim model 'nope'"):
        Aircraft(model="nope")


def test_model_jsbsim_cannot_load_is_a_user_error(tmp_path) -> None:
    d = tmp_path / "aircraft" / "broken"
    d.mkdir(parents=True)
    (d / "broken.xml").write_text("<fdm_config name='broken'></fdm_config>")
    with pytest.raises(UserError, match="could not load the model 'broken'"):
        Aircraft(model="broken", root_dir=str(tmp_path))


@pytest.mark.parametrize(
    "tables,match",
    [
        (
            [{"phase": "cruise", "duration_s": 10}],
            r"phases\[0\]: the first phase must be a takeoff",
        ),
        ([{"phase": "takeoff"}, {"phase": "climb"}], r"phases\[1\]\.altitude_m: required"),
        (
            [{"phase": "takeoff"}, {"phase": "climb", "altitude_m": 1e5}],
            r"phases\[1\]\.altitude_m = 100000: must be in",
        ),
        (
            [{"phase": "takeoff"}, {"phase": "climb", "altitude_m": "high"}],
            r"phases\[1\]\.altitude_m: expected a number",
        ),
        ([{"phase": "takeoff"}, {"phase": "loop"}], r"phases\[1\]\.phase = 'loop': must be one of"),
        ([{"phase": "takeoff", "flaps": 1}], r"phases\[0\] \(takeoff\): unknown key\(s\) flaps"),
        (
            [{"phase": "takeoff"}, {"phase": "cruise"}],
            r"phases\[1\] \(cruise\): give duration_s or distance_m",
        ),
        (
            [{"phase": "takeoff"}, {"phase": "approach", "altitude_m": 600}],
            r"phases\[1\]\.to: an approach needs",
        ),
        (
            [
                {"phase": "takeoff"},
                {"phase": "cruise", "heading_deg": 90, "waypoints": [[0, 0]], "duration_s": 5},
            ],
            "not both",
        ),
        (
            [{"phase": "takeoff"}, {"phase": "cruise", "waypoints": [[0]], "duration_s": 5}],
            r"phases\[1\]\.waypoints: a waypoint is",
        ),
        ([{"phase": "takeoff"}, {"phase": "takeoff"}], r"phases\[1\]\.phase: only the first phase"),
        ([], "no phases"),
    ],
)
def test_bad_plans_name_the_phase_and_key(tables, match) -> None:
    with pytest.raises(UserError, match=match):
        FlightPlan.from_dicts(tables)


def test_extra_keys_of_other_components_can_be_skipped() -> None:
    plan = FlightPlan.from_dicts(
        [{"phase": "takeoff", "demand_W": 200e3}], extra_keys=("demand_W",)
    )
    assert plan.names == ("takeoff",)


def test_unknown_airfield_point_and_runway() -> None:
    with pytest.raises(
        UserError, match=r"phases\[1\]\.waypoints: airfield LJMB has no point 'NOWHERE'"
    ):
        Aircraft([{"phase": "takeoff"}, {"phase": "cruise", "waypoints": ["NOWHERE"]}])
    with pytest.raises(UserError, match="LJMB has no runway '09'"):
        Aircraft([{"phase": "takeoff", "runway": "09"}])
    with pytest.raises(UserError, match="unknown airfield 'XXXX'"):
        airfield("XXXX")


def test_impossible_initial_conditions() -> None:
    with pytest.raises(ParameterError, match="ref_lat_deg"):
        dataclasses.replace(LJMB, ref_lat_deg=95.0)
    with pytest.raises(ParameterError, match="ground_elevation_m"):
        Airfield(
            icao="X",
            name="x",
            ref_lat_deg=0,
            ref_lon_deg=0,
            ground_elevation_m=9000.0,
            runways=dict(LJMB.runways),
            default_runway="32",
        )
    with pytest.raises(ParameterError, match="dt_s"):
        Aircraft(dt_s=0.5)


def test_non_finite_power_is_refused() -> None:
    ac = Aircraft(DEFAULT_PLAN_DICTS)
    with pytest.raises(UserError, match="non-finite power"):
        ac.step(math.nan)
