"""Ablations: the uninformative lever's scenes do not depend on the powertrain (the same scenes
for any state), the pilot overrides switch the channels off, and the checks pass or fail on
tables built to pass or fail."""

from __future__ import annotations

import math

from cosim.contracts.messages import PowertrainState
from cosim.experiments.ablations import PILOT_OVERRIDES, UninformativeCues, check_ablations
from cosim.experiments.workload_pilot import WorkloadPilotParams


def pt(t_s, powera_W, bat):
    return PowertrainState(
        t_s=t_s, powerd_W=100e3, powera_W=powera_W, power_shaft_W=100e3, ice_power_W=90e3,
        generator_power_W=85e3, battery_power_W=20e3, motor_power_W=105e3, ice_available_W=90e3,
        soc_norm=0.3, bat_stat=bat, charging=False, regenerating=False, flow_case="c",
        fuel_kg=30.0, battery_temp_K=300.0,
    )  # fmt: skip


def test_uninformative_scenes_ignore_the_powertrain():
    a, b = UninformativeCues(seed=7), UninformativeCues(seed=7)
    seen = set()
    for i in range(6000):  # 60 s at 100 Hz
        t = i * 0.01
        sa = a.scene(pt(t, 184e3, "normal"), 0.1)
        sb = b.scene(pt(t, 91e3 if t > 20 else 184e3, "low" if t > 40 else "normal"), 0.1)
        assert (sa.friction, sa.graininess, sa.bumps, sa.return_force) == (
            sb.friction, sb.graininess, sb.bumps, sb.return_force,
        )  # fmt: skip
        assert sa.return_force is None and not sa.bumps and sa.cues == ()
        seen.add((sa.friction.coulomb_N, sa.graininess is not None))
    assert len(seen) >= 2  # it does change: the pilot has changes to feel
    assert UninformativeCues(seed=7).scene(pt(0, 1, "low"), 0.1, cues_on=False).cues == ()


def test_pilot_overrides_switch_the_channels_off():
    p = WorkloadPilotParams().with_overrides(PILOT_OVERRIDES["blind"])
    assert not p.visual.enabled and not p.haptic.enabled
    p = WorkloadPilotParams().with_overrides(PILOT_OVERRIDES["touch_off"])
    assert p.visual.enabled and not p.haptic.enabled


def cell(ablation, kind, cues, med, lo, hi, miss):
    return {"ablation": ablation, "kind": kind, "cues": cues, "hand": "a", "n": 5,
            "median_s": med, "ci_low_s": lo, "ci_high_s": hi, "miss_fraction": miss}  # fmt: skip


def test_checks_pass_and_fail_as_built():
    nan = math.nan
    good = [
        cell("blind", "beyond_powera", True, nan, nan, nan, 1.0),
        cell("blind", "beyond_powera", False, nan, nan, nan, 1.0),
        cell("touch_off", "beyond_powera", True, 8.0, 3.0, 14.0, 0.4),
        cell("touch_off", "beyond_powera", False, 9.0, 4.0, nan, 0.4),
        cell("uninformative_lever", "beyond_powera", True, 9.0, 5.0, 15.0, 0.4),
        cell("uninformative_lever", "beyond_powera", False, 8.0, 4.0, 14.0, 0.4),
    ]
    assert all(ok for _, ok, _ in check_ablations(good, ["hand"]))
    bad = [
        cell("blind", "beyond_powera", True, 0.8, 0.7, 0.9, 0.0),
        cell("touch_off", "beyond_powera", True, 0.8, 0.7, 0.9, 0.0),
        cell("touch_off", "beyond_powera", False, 9.0, 4.0, 14.0, 0.4),
        cell("uninformative_lever", "beyond_powera", True, 0.8, 0.7, 0.9, 0.0),
        cell("uninformative_lever", "beyond_powera", False, 9.0, 4.0, 14.0, 0.4),
    ]
    assert not any(ok for _, ok, _ in check_ablations(bad, ["hand"]))


def test_the_evidence_names_the_channel_that_noticed():
    eps = {"uninformative_lever": [
        {"kind": "beyond_powera", "cues": True, "channel": "visual"},
        {"kind": "beyond_powera", "cues": True, "channel": "haptic"},
        {"kind": "beyond_powera", "cues": False, "channel": "visual"},
    ]}  # fmt: skip
    nan = math.nan
    table = [
        cell("uninformative_lever", "beyond_powera", True, 9.0, 5.0, 15.0, 0.4),
        cell("uninformative_lever", "beyond_powera", False, 8.0, 4.0, 14.0, 0.4),
        cell("blind", "beyond_powera", True, nan, nan, nan, 1.0),
    ]
    (_, _, _blind), (_, _, unin) = check_ablations(table, ["hand"], eps)
    assert "noticed through touch: 1 of 2" in unin
