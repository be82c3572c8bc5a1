"""The host's frames for observers (cosim/host/observer_frames.py `FrameSchedule`): how many,
and that a view fed the frames sums the same time per flow case and per cue as one fed every
exchange step (the reference: the streams at their own rate)."""

from __future__ import annotations

import random

import pytest

from cosim.contracts.messages import HapticScene, LeverIntent
from cosim.host.observer_frames import FrameSchedule
from tests.web.test_view import ac, lv, pt
from web.view import View

pytestmark = pytest.mark.parallel

DT = 0.01  # the exchange step (100 Hz)


def _steps(n: int, seed: int = 1):
    """n exchange steps with a flow case and a cue set that change now and then."""
    rnd = random.Random(seed)
    case, cues = "a", ()
    for i in range(n):
        t = round(DT * (i + 1), 6)
        if rnd.random() < 0.02:
            case = rnd.choice("abcdef")
        if rnd.random() < 0.015:
            cues = rnd.choice(((), ("soc_low",), ("power_wall",), ("soc_low", "power_wall")))
        yield (
            t,
            ac(t, 50.0 * t),
            pt(t, case=case),
            LeverIntent(seq=i, t_s=t, position_m=0.05, source="pilot"),
            lv(t, 0.05, seq=2 * i),
            HapticScene(seq=i, t_s=t, cues=cues),
        )


def test_frames_come_at_the_aircraft_rate_while_nothing_changes():
    fs = FrameSchedule(30.0)
    n = sum(
        len(fs.offer(DT * (i + 1), ac(0, 0), pt(DT * (i + 1)), None, None, None))
        for i in range(1000)
    )
    assert n == 301  # 0.01-10 s at 30 Hz: one in each of the 301 grid intervals it touches


def test_a_change_puts_the_step_before_it_and_its_own():
    fs = FrameSchedule(30.0)
    assert len(fs.offer(0.01, ac(0, 0), pt(0.01), None, None, None)) == 1
    assert fs.offer(0.02, ac(0, 0), pt(0.02), None, None, None) == []
    out = fs.offer(0.03, ac(0, 0), pt(0.03, case="c"), None, None, None)
    assert [f.t_s for f in out] == [0.02, 0.03]
    assert [f.powertrain.flow_case for f in out] == ["a", "c"]


@pytest.mark.parametrize("n", [6000, 5999])  # the last step on the 30 Hz grid, and off it
def test_a_view_fed_the_frames_sums_flow_case_and_cue_times_as_one_fed_every_step(n):
    """Every step's streams into one view, the frames (and, at the end, `flush`: the host's
    at the mission's end event) into another: the same sums, the same last state."""
    every, framed = View(), View()
    fs = FrameSchedule(30.0)
    n_frames = 0
    for t, a, p, i, s, sc in _steps(n):
        for key, msg in (("lever/scene", sc), ("lever/intent", i), ("host/powertrain", p),
                         ("host/aircraft", a), ("lever/state", s)):  # fmt: skip
            every.feed(key, msg)
        for f in fs.offer(t, a, p, i, s, sc):
            framed.feed("host/observer", f.__class__(**{**_fields(f), "seq": n_frames}))
            n_frames += 1
    for f in fs.flush():
        framed.feed("host/observer", f.__class__(**{**_fields(f), "seq": n_frames}))
        n_frames += 1
    assert n_frames < n / 2  # far fewer messages than the streams (here ~0.4 of the steps)
    e, f = every.snapshot(), framed.snapshot()
    assert set(e.flow_time_s) == set(f.flow_time_s) and len(e.flow_time_s) > 2
    for case, s in e.flow_time_s.items():
        assert f.flow_time_s[case] == pytest.approx(s, abs=1e-9), case
    assert set(e.cue_time_s) == set(f.cue_time_s) and e.cue_time_s
    for cue, s in e.cue_time_s.items():
        assert f.cue_time_s[cue] == pytest.approx(s, abs=1e-9), cue
    assert f.powertrain == e.powertrain and f.lever == e.lever and f.scene == e.scene


def test_without_the_step_before_a_change_the_sums_would_differ():
    """The ablation: frames only on the grid and at the change itself (no held frame) give
    the interval before a change to the new case; the sums then differ."""
    every, framed = View(), View()
    fs = FrameSchedule(30.0)
    for k, (t, a, p, i, s, sc) in enumerate(_steps(6000)):
        for key, msg in (("lever/scene", sc), ("host/powertrain", p)):
            every.feed(key, msg)
        out = fs.offer(t, a, p, i, s, sc)
        for f in out[-1:]:  # the held frame left out
            framed.feed("host/observer", f.__class__(**{**_fields(f), "seq": k}))
    e, f = every.snapshot().flow_time_s, framed.snapshot().flow_time_s
    assert any(abs(f.get(c, 0.0) - s) > 0.05 for c, s in e.items()), (e, f)


def _fields(f):
    return {name: getattr(f, name) for name in f.__struct_fields__}


def test_idle_frames_come_now_and_then_the_held_one_first():
    clock = [0.0]
    fs = FrameSchedule(30.0, clock=lambda: clock[0])
    fs.offer(0.01, ac(0, 0), pt(0.01), None, None, None)  # put
    fs.offer(0.02, ac(0, 0), pt(0.02), None, None, None)  # held
    parts = (0.02, ac(0, 0), pt(0.02), None, lv(0.02, 0.07), None)
    first = fs.idle(*parts)
    assert [f.t_s for f in first] == [0.02, 0.02] and first[1].state.position_m == 0.07
    clock[0] = 0.1
    assert fs.idle(*parts) == []  # within IDLE_PERIOD_S
    clock[0] = 0.25
    assert len(fs.idle(*parts)) == 1
