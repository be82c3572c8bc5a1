"""cosim.host.failsafe: hold the last valid demand, ramp to the safe value at the set rate, take a lever back."""

from __future__ import annotations

import math

import pytest

from cosim.contracts.errors import ParameterError
from cosim.host.failsafe import Failsafe, FailsafeParams

DT = 0.01


def run(fs: Failsafe, t0: float, n: int, healthy: bool, demand, on_ground=False):
    out = []
    for i in range(n):
        t = round(t0 + i * DT, 10)
        d = demand(t) if callable(demand) else demand
        out.append((t, fs.update(t, healthy, d, on_ground)))
    return out


def test_follows_the_lever_while_healthy():
    fs = Failsafe()
    trace = run(fs, 0.0, 50, True, lambda t: 1e3 * t)
    assert all(d == pytest.approx(1e3 * t) for t, d in trace)
    assert fs.state == "ok" and not fs.active and fs.events == []


def test_hold_then_ramp_to_the_safe_value_at_the_rate():
    p = FailsafeParams(hold_s=0.5, ramp_W_s=20e3, safe_flight_W=80e3)
    fs = Failsafe(p)
    run(fs, 0.0, 100, True, 150e3)  # 150 kW until t = 0.99
    lost = run(fs, 1.0, 1000, False, None)  # lever lost from t = 1.0
    # hold: exactly the last valid demand until t = 1.0 + hold_s
    held = [d for t, d in lost if t < 1.0 + p.hold_s]
    assert held and all(d == 150e3 for d in held)
    # ramp: slope -ramp_W_s, analytic: d(t) = 150 kW - 20 kW/s * (t - 1.5) until 80 kW
    for t, d in lost:
        if t >= 1.0 + p.hold_s:
            expected = max(150e3 - p.ramp_W_s * (t - 1.5), 80e3)
            assert d == pytest.approx(expected, abs=p.ramp_W_s * DT + 1e-6)
    # it reaches the safe value after (150-80)/20 = 3.5 s of ramp and stays there
    assert lost[-1][1] == 80e3 and fs.state == "safe"
    kinds = [e.kind for e in fs.pop_events()]
    assert kinds == ["lever_lost", "failsafe_ramp", "failsafe_safe"]
    assert fs.losses == 1 and fs.lost_at_s == 1.0


def test_on_the_ground_the_safe_value_is_idle_and_ramp_goes_up_from_regen():
    fs = Failsafe(FailsafeParams(hold_s=0.0, ramp_W_s=10e3, safe_ground_W=0.0))
    run(fs, 0.0, 10, True, -20e3, on_ground=True)
    trace = run(fs, 0.1, 300, False, None, on_ground=True)
    assert all(-20e3 <= d <= 0.0 for _, d in trace)
    assert [d for _, d in trace] == sorted(d for _, d in trace)  # monotonic towards 0
    assert trace[-1][1] == 0.0


def test_a_lever_that_comes_back_is_taken_back_at_the_recover_rate():
    p = FailsafeParams(hold_s=0.2, ramp_W_s=50e3, recover_W_s=40e3, safe_flight_W=80e3)
    fs = Failsafe(p)
    run(fs, 0.0, 10, True, 100e3)
    run(fs, 0.1, 200, False, None)
    assert fs.state == "safe" and fs.demand_W == 80e3
    # the restarted lever asks for 20 kW (its idle region): the demand goes down at 40 kW/s
    back = run(fs, 2.1, 300, True, 20e3)
    assert back[0][1] < 80e3 and fs.state == "ok"
    n_ramp = sum(1 for _, d in back if d != 20e3)
    assert n_ramp == math.ceil((80e3 - 20e3) / (p.recover_W_s * DT)) - 1
    kinds = [e.kind for e in fs.pop_events()]
    assert kinds == [
        "lever_lost",
        "failsafe_ramp",
        "failsafe_safe",
        "lever_back",
        "lever_recovered",
    ]


def test_lost_again_while_recovering_holds_where_it_is():
    fs = Failsafe(FailsafeParams(hold_s=0.1, recover_W_s=1e3))
    run(fs, 0.0, 5, True, 50e3)
    run(fs, 0.05, 50, False, None)
    run(fs, 0.55, 5, True, 0.0)
    d_before = fs.demand_W
    assert fs.update(0.6, False, None) == d_before and fs.state == "hold"
    assert fs.losses == 2


def test_a_non_finite_demand_counts_as_lost():
    fs = Failsafe()
    fs.update(0.0, True, 10e3)
    assert fs.update(0.01, True, math.nan) == 10e3 and fs.state == "hold"


@pytest.mark.parametrize(
    "kw",
    [{"hold_s": -1.0}, {"ramp_W_s": 0.0}, {"recover_W_s": math.inf}, {"safe_flight_W": math.nan}],
)
def test_bad_parameters_are_rejected(kw):
    with pytest.raises(ParameterError):
        FailsafeParams(**kw)
