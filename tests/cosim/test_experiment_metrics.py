"""Experiment metrics and statistics against hand-computed references: time and energy beyond
the power available, reaction time and missed cues on synthetic traces, lever reversals and
path, Cohen's d and Hedges' g, and the t-based 95 % confidence interval."""

from __future__ import annotations

import math

import pytest

from cosim.contracts.messages import LeverState, PowertrainState
from cosim.experiments.definition import MetricParams
from cosim.experiments.metrics import TrialMeter
from cosim.experiments.stats import describe, effect_size

DT = 0.01


def pt(
    powerd_W: float, powera_W: float, soc: float = 0.5, fuel: float = 30.0, bat="normal", bat_W=0.0
):
    return PowertrainState(
        powerd_W=powerd_W, powera_W=powera_W, power_shaft_W=min(powerd_W, powera_W),
        ice_power_W=0.0, generator_power_W=0.0, battery_power_W=bat_W, motor_power_W=0.0,
        ice_available_W=0.0, soc_norm=soc, bat_stat=bat, charging=False, regenerating=False,
        flow_case="", fuel_kg=fuel, battery_temp_K=300.0,
    )  # fmt: skip


def lv(x: float, f_meas: float = 0.0, f_ref: float = 0.0) -> LeverState:
    return LeverState(
        position_m=x, velocity_m_s=0.0, force_meas_N=f_meas, force_ref_N=f_ref, motor_force_N=0.0
    )


def test_time_and_energy_beyond_powera():
    """Demand 20 kW beyond the power available for 2.00 s: 2 s and 40 kJ."""
    m = TrialMeter(MetricParams(tolerance_W=1000.0))
    for i in range(601):
        t = i * DT
        beyond = 1.0 <= t < 3.0 - 1e-9
        m(i, t, None, pt(120e3 if beyond else 90e3, 100e3), None, lv(0.05))
    out = m.metrics()
    assert out["time_beyond_powera_s"] == pytest.approx(2.0, abs=DT + 1e-9)
    assert out["energy_beyond_powera_kJ"] == pytest.approx(40.0, abs=20e3 * DT / 1e3 + 1e-9)


def test_reaction_time_and_missed_cue():
    """First cue: the intent drops 3 mm 1.5 s after onset -> RT 1.5 s. Second: no response -> missed."""
    intent = {"x": 0.10}
    p = MetricParams(response_window_s=5.0, response_drop_m=0.002, merge_gap_s=2.0)
    m = TrialMeter(p, intent_m=lambda: intent["x"])
    t = 0.0
    step = 0

    def feed(duration_s, powerd, powera):
        nonlocal t, step
        for _ in range(round(duration_s / DT)):
            m(step, t, None, pt(powerd, powera), None, lv(intent["x"]))
            t += DT
            step += 1

    feed(1.0, 90e3, 100e3)
    onset = t
    feed(1.5, 120e3, 100e3)  # cue on, pilot still pushing
    intent["x"] = 0.097  # 3 mm aft
    assert t - onset == pytest.approx(1.5)
    feed(1.0, 120e3, 100e3)
    feed(3.0, 90e3, 100e3)  # condition off long enough: the next onset is a new cue
    feed(6.0, 120e3, 100e3)  # no response within the 5 s window
    out = m.metrics()
    assert out["reaction_time_s"] == pytest.approx(1.5, abs=DT + 1e-9)
    assert out["cues_total"] == 2
    assert out["cues_missed"] == 1
    assert m.response_signal() == "intent"


def test_reversals_path_force_and_soc():
    """A triangle 0 -> 40 mm -> 10 mm -> 30 mm: two reversals, path 90 mm; force stats; SoC/fuel."""
    xs = [i * 0.001 for i in range(41)] + [0.040 - i * 0.001 for i in range(1, 31)]
    xs += [0.010 + i * 0.001 for i in range(1, 21)]
    m = TrialMeter()
    for i, x in enumerate(xs):
        soc = 0.6 - 0.001 * i if i < 50 else 0.55 + 0.0005 * (i - 50)
        m(i, i * DT, None, pt(50e3, 100e3, soc=soc, fuel=30.0 - 0.01 * i), None, lv(x, 4.0, 5.0))
    out = m.metrics()
    assert out["lever_reversals"] == 2
    assert out["lever_path_m"] == pytest.approx(0.090, abs=1e-9)
    assert out["mean_force_N"] == pytest.approx(4.0)
    assert out["effort_N_s"] == pytest.approx(4.0 * (len(xs) - 1) * DT)
    assert out["hand_work_J"] == pytest.approx(4.0 * 0.090)
    assert out["force_rms_error_N"] == pytest.approx(1.0)
    assert out["soc_min_norm"] == pytest.approx(0.55)  # the turn at i = 50
    assert out["soc_end_norm"] == pytest.approx(0.55 + 0.0005 * (len(xs) - 1 - 50))
    assert out["fuel_used_kg"] == pytest.approx(0.01 * (len(xs) - 1))


def test_effect_sizes_against_hand_computation():
    """a = 1,2,3 and b = 4,5,6: pooled SD 1, d = -3, g = d (1 - 3/(4*6 - 9)) = -2.4."""
    e = effect_size([1, 2, 3], [4, 5, 6])
    assert e["diff"] == pytest.approx(-3.0)
    assert e["d"] == pytest.approx(-3.0)
    assert e["g"] == pytest.approx(-2.4)
    assert 0 < e["p_welch"] < 0.05
    assert math.isnan(effect_size([1.0], [2.0, 3.0])["d"])  # too few for an SD


def test_confidence_interval_uses_student_t():
    """n = 3, mean 2, sd 1: half width t(0.975, 2) / sqrt 3 = 4.3027 / 1.7321 = 2.4841."""
    s = describe([1.0, 2.0, 3.0, math.nan])
    assert s["n"] == 3 and s["mean"] == pytest.approx(2.0) and s["sd"] == pytest.approx(1.0)
    assert s["ci_hi"] - s["mean"] == pytest.approx(4.302653 / math.sqrt(3), rel=1e-5)
