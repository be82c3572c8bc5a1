"""Cue logic (seed paper, section 2.1): each rule fires on the paper's condition and not otherwise."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim.contracts.errors import ParameterError
from cosim.contracts.messages import PowertrainState
from lever.cues import CUE_RULES, CueLogic, CueParams
from lever.mapping import PowerLeverMap
from powertrain.motor import shaft_from_dc_W
from powertrain.params import MotorParams

MAP = PowerLeverMap()


def pt(**kw) -> PowertrainState:
    """An ICE-alone cruise state (80 kW shaft from the generator), fields overridable."""
    base = dict(
        t_s=1.0,
        powerd_W=80e3,
        powera_W=200e3,
        power_shaft_W=80e3,
        ice_power_W=95e3,
        generator_power_W=85e3,
        battery_power_W=0.0,
        motor_power_W=85e3,
        ice_available_W=100e3,
        soc_norm=0.8,
        bat_stat="normal",
        charging=False,
        regenerating=False,
        flow_case="a",
        fuel_kg=50.0,
        battery_temp_K=300.0,
        failures=(),
        regen_available_W=25e3,
    )
    base.update(kw)
    return PowertrainState(**base)


def x_of(power_W: float) -> float:
    """Independent reference of the lever map above the regen zone (linear, 0 W at regen_end)."""
    return MAP.regen_end_m + power_W / MAP.max_power_W * (MAP.stroke_m - MAP.regen_end_m)


def test_ice_alone_gives_low_friction_only():
    s = CueLogic().scene(pt(), x_of(40e3))
    assert s.cues == ("ice_only_friction",)
    assert s.friction.coulomb_N == CueParams().friction_low_N
    assert s.bumps == () and s.return_force is None and s.graininess is None


def test_ice_charging_battery_is_still_ice_alone():
    s = CueLogic().scene(pt(battery_power_W=-10e3, charging=True, flow_case="b"), x_of(60e3))
    assert s.cues == ("ice_only_friction",)


def test_battery_depleting_gives_high_friction():
    state = pt(powerd_W=150e3, power_shaft_W=150e3, battery_power_W=65e3, flow_case="c")
    s = CueLogic().scene(state, x_of(150e3))
    assert "battery_depleting_friction" in s.cues
    assert "ice_only_friction" not in s.cues
    assert s.friction.coulomb_N == CueParams().friction_high_N == 10.0  # paper's F_c


def test_small_battery_trickle_is_not_depletion():
    s = CueLogic().scene(pt(battery_power_W=100.0), x_of(80e3))
    assert "battery_depleting_friction" not in s.cues


def test_battery_alone_after_ice_failure_depletes_and_has_no_border_bump():
    state = pt(
        ice_power_W=0.0,
        generator_power_W=0.0,
        ice_available_W=0.0,
        battery_power_W=85e3,
        failures=("ice",),
        flow_case="d",
    )
    logic = CueLogic()
    for x in (MAP.regen_end_m, x_of(10e3), x_of(80e3)):
        s = logic.scene(state, x)
        assert "battery_depleting_friction" in s.cues
        assert "assist_border_bump" not in s.cues


def test_assist_border_bump_at_ice_share_both_ways():
    p = CueParams()
    # the ICE's 100 kW DC through the powertrain's own motor loss law
    border = x_of(shaft_from_dc_W(100e3, MotorParams()))
    logic = CueLogic()
    # approaching from below and from above: the same bump at the same place
    for x in (border - 0.01, border, border + 0.01):
        s = logic.scene(pt(), x)
        assert "assist_border_bump" in s.cues
        (bump,) = s.bumps
        assert bump.center_m == pytest.approx(border, abs=0.5e-4)  # on the 0.1 mm grid
        assert bump.max_N == p.bump_max_N and bump.width_m == p.bump_width_m
    # far from the border: no bump
    for x in (border - 0.03, border + 0.03):
        assert "assist_border_bump" not in logic.scene(pt(), x).cues


def test_assist_border_moves_with_the_ice_available_power():
    logic = CueLogic()
    b1 = logic.assist_border_m(pt(ice_available_W=100e3))
    b2 = logic.assist_border_m(pt(ice_available_W=50e3))
    # DC minus the motor's losses (no-load 2 kW + 1.5 % + k2 P^2): about 95.7 and 47.3 kW
    m = MotorParams()
    for dc, b in ((100e3, b1), (50e3, b2)):
        shaft = shaft_from_dc_W(dc, m)
        assert shaft + m.loss_p0_W + m.loss_k1 * shaft + m.loss_k2_per_W * shaft**2 == (
            pytest.approx(dc, rel=1e-12)
        )
        assert b == pytest.approx(x_of(shaft))
    # the ICE covers all that is available: the battery cannot assist, no border
    assert logic.assist_border_m(pt(ice_available_W=100e3, powera_W=90e3)) is None


def test_return_force_beyond_power_available():
    p = CueParams()
    state = pt(powera_W=120e3, powerd_W=150e3)
    logic = CueLogic()
    wall = x_of(120e3)
    s = logic.scene(state, x_of(150e3))
    assert "beyond_available_return_force" in s.cues
    assert s.return_force.onset_m == pytest.approx(wall)
    assert s.return_force.force_N == p.return_force_N
    # well below powera: no wall
    assert "beyond_available_return_force" not in logic.scene(state, wall - 0.03).cues
    # powera at the full stroke: no wall anywhere
    assert "beyond_available_return_force" not in logic.scene(pt(), MAP.stroke_m).cues


def test_wall_moves_aft_when_a_battery_string_is_lost():
    logic = CueLogic()
    w1 = logic.available_border_m(pt(powera_W=180e3))
    w2 = logic.available_border_m(pt(powera_W=140e3, failures=("battery_string",)))
    assert w2 < w1
    assert w2 == pytest.approx(x_of(140e3))


@pytest.mark.parametrize(("bat_stat", "level"), [("low", 2.5), ("empty", 5.0)])
def test_graininess_for_low_and_empty_battery(bat_stat, level):
    s = CueLogic().scene(pt(bat_stat=bat_stat, soc_norm=0.1), x_of(80e3))
    assert "battery_low_graininess" in s.cues
    assert s.graininess.max_N == level
    assert s.graininess.start_m == 0.0 and s.graininess.end_m == MAP.stroke_m
    # graininess supplements the friction, never replaces it
    assert s.friction is not None and "ice_only_friction" in s.cues


def test_no_graininess_with_a_normal_battery():
    assert "battery_low_graininess" not in CueLogic().scene(pt(), x_of(80e3)).cues


def test_regeneration_gives_very_low_friction():
    state = pt(
        powerd_W=-20e3,
        power_shaft_W=-18e3,
        battery_power_W=-17e3,
        motor_power_W=-17e3,
        regenerating=True,
        charging=True,
        flow_case="e",
    )
    s = CueLogic().scene(state, MAP.position_m(-20e3))
    assert s.cues[0] == "regen_friction"
    assert s.friction.coulomb_N == CueParams().friction_very_low_N
    assert "ice_only_friction" not in s.cues and "battery_depleting_friction" not in s.cues


def test_regen_entry_bump_only_when_moving_backward_towards_the_zone():
    p = CueParams()
    logic = CueLogic()
    border = MAP.regen_end_m
    # moving backward from 30 mm to the border: the light bump appears near it
    seen = []
    for i in range(31):
        x = 0.030 - i * 0.001
        s = logic.scene(pt(), x)
        if "regen_entry_bump" in s.cues:
            seen.append(x)
            bump = next(b for b in s.bumps if b.max_N == p.regen_bump_max_N)
            assert bump.center_m == border and bump.width_m == p.regen_bump_width_m
    assert seen and min(seen) <= border + 1e-9
    assert max(seen) <= border + p.approach_window_m + 1e-9
    # moving forward out of the zone: no regen bump
    logic = CueLogic()
    for i in range(31):
        s = logic.scene(pt(), 0.005 + i * 0.001)
        assert "regen_entry_bump" not in s.cues


def test_no_regen_entry_bump_with_a_full_battery():
    logic = CueLogic()
    for i in range(20):
        s = logic.scene(pt(soc_norm=0.995), 0.030 - i * 0.001)
        assert "regen_entry_bump" not in s.cues


def test_cues_off_gives_the_neutral_scene():
    logic = CueLogic()
    state = pt(bat_stat="empty", powera_W=100e3, battery_power_W=50e3)
    s = logic.scene(state, x_of(120e3), cues_on=False)
    assert s.cues == ()
    assert s.bumps == () and s.graininess is None and s.return_force is None
    assert s.friction.coulomb_N == CueParams().friction_neutral_N


def test_no_rule_on_the_ground_with_nothing_running():
    state = pt(
        powerd_W=0.0,
        power_shaft_W=0.0,
        ice_power_W=0.0,
        generator_power_W=0.0,
        motor_power_W=0.0,
        flow_case="",
    )
    s = CueLogic().scene(state, 0.0)
    assert s.cues == ()
    assert s.friction.coulomb_N == CueParams().friction_neutral_N


@settings(max_examples=300, deadline=None)
@given(
    shaft=st.floats(-40e3, 200e3),
    battery=st.floats(-50e3, 150e3),
    ice_av=st.floats(0, 100e3),
    powera=st.floats(0, 200e3),
    x=st.floats(0, 0.15),
    bat=st.sampled_from(["normal", "low", "empty"]),
)
def test_exactly_one_friction_and_known_rules(shaft, battery, ice_av, powera, x, bat):
    state = pt(
        power_shaft_W=shaft,
        battery_power_W=battery,
        ice_available_W=ice_av,
        powera_W=powera,
        bat_stat=bat,
        regenerating=shaft < 0,
    )
    s = CueLogic().scene(state, x)
    assert set(s.cues) <= set(CUE_RULES)
    frictions = {"ice_only_friction", "battery_depleting_friction", "regen_friction"}
    assert len(frictions & set(s.cues)) <= 1
    assert s.friction is not None
    assert len(s.bumps) <= 2
    total_static_N = (
        s.friction.stiction_N
        + (s.return_force.force_N if s.return_force else 0)
        + (2 * s.graininess.max_N if s.graininess else 0)
    )
    assert total_static_N <= 35.0  # within a ~20 N continuous, ~40 N peak linear motor


def test_invalid_params_are_rejected():
    with pytest.raises(ParameterError, match="friction levels"):
        CueParams(friction_low_N=20.0)
    with pytest.raises(ParameterError, match="bump_width_m"):
        CueParams(bump_width_m=0.0)


def test_regen_entry_bump_goes_when_the_lever_stops():
    logic = CueLogic()
    hold = CueParams().motion_hold_s
    t = 0.0
    for i in range(6):  # backward from 30 mm to 20 mm at 200 mm/s
        t = i * 0.01
        s = logic.scene(pt(t_s=t), 0.030 - i * 0.002)
    assert "regen_entry_bump" in s.cues
    # the lever rests at 20 mm: still "moving backward" for motion_hold_s, then not
    assert "regen_entry_bump" in logic.scene(pt(t_s=t + hold * 0.5), 0.020).cues
    assert "regen_entry_bump" not in logic.scene(pt(t_s=t + hold * 1.5), 0.020).cues
    # a creep smaller than the hysteresis does not re-arm it
    assert "regen_entry_bump" not in logic.scene(pt(t_s=t + hold * 2), 0.0195).cues


def test_no_regen_entry_bump_without_regeneration_available():
    logic = CueLogic()
    for i in range(20):  # on the ground: the propeller cannot regenerate
        s = logic.scene(pt(t_s=i * 0.01, regen_available_W=0.0), 0.030 - i * 0.001)
        assert "regen_entry_bump" not in s.cues


def test_an_unchanged_scene_is_reissued_and_a_change_gives_a_new_one():
    logic = CueLogic()
    a = logic.scene(pt(t_s=1.0), x_of(40e3))
    b = logic.scene(pt(t_s=1.01, powera_W=199_990.0), x_of(40e3) + 1e-5)
    assert b is a and b.seq == a.seq and b.t_s == 1.0
    c = logic.scene(pt(t_s=1.02, battery_power_W=50e3), x_of(40e3))
    assert c.seq == a.seq + 1 and c.t_s == 1.02
    assert c.cues == ("battery_depleting_friction",)
    # the wall moves on the 0.1 mm grid with powera
    w1 = logic.scene(pt(t_s=2.0, powera_W=150e3), x_of(150e3)).return_force.onset_m
    w2 = logic.scene(pt(t_s=2.01, powera_W=140e3), x_of(150e3)).return_force.onset_m
    assert w1 == pytest.approx(x_of(150e3), abs=0.5e-4)
    assert w2 == pytest.approx(x_of(140e3), abs=0.5e-4)
