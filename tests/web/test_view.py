"""The view model: decimated bounded tracks, trail by flow case, stats, resets, replay seeking."""

import itertools
import math

import pytest

from cosim.contracts.messages import (
    AircraftState,
    Command,
    Event,
    HapticScene,
    LeverState,
    PowertrainState,
)
from web import panels
from web.replay import Player
from web.view import Track, TrackParams, View, topic


def pt(t, case="a", powerd=50e3, failures=(), soc=0.8):
    return PowertrainState(
        t_s=t, powerd_W=powerd, powera_W=120e3, power_shaft_W=powerd, ice_power_W=45e3,
        generator_power_W=40e3, battery_power_W=powerd - 40e3, motor_power_W=powerd,
        ice_available_W=40e3, soc_norm=soc, bat_stat="normal", charging=False,
        regenerating=False, flow_case=case, fuel_kg=30.0, battery_temp_K=300.0, failures=failures,
    )  # fmt: skip


def ac(t, east):
    return AircraftState(
        t_s=t, east_m=east, north_m=0.0, up_m=100.0, lat_deg=0.0, lon_deg=0.0, roll_rad=0.0,
        pitch_rad=0.0, heading_rad=math.pi / 2, tas_m_s=50.0, cas_m_s=50.0, climb_m_s=0.0,
        on_ground=False, phase="cruise",
    )  # fmt: skip


def lv(t, x, seq=0):
    return LeverState(
        t_s=t, seq=seq, position_m=x, velocity_m_s=0.0, force_meas_N=3.0, force_ref_N=4.0,
        motor_force_N=0.0,
    )  # fmt: skip


def test_topic_strips_the_run_prefix():
    assert topic("flightdeck/r1/host/aircraft") == "host/aircraft"
    assert topic("lever/state") == "lever/state"


def test_track_keeps_one_sample_per_dt_and_at_most_its_window():
    tr = Track(TrackParams(dt_s=0.1, window_s=1.0), ("y",))
    for i in range(1000):  # 10 s at 100 Hz
        tr.add(i / 100.0, float(i))
    t, _y = tr.arrays()
    assert len(t) == tr.params.capacity == 11
    assert all(math.isclose(b - a, 0.1, abs_tol=1e-9) for a, b in itertools.pairwise(t))
    assert math.isclose(t[-1], 9.9, abs_tol=1e-9)


def test_trail_breaks_on_distance_and_on_flow_case_change():
    v = View(trail_step_m=10.0)
    v.feed("host/powertrain", pt(0.0, "a"))
    for i in range(100):  # 1 m a message: a point each 10 m
        v.feed("host/aircraft", ac(i * 0.03, float(i)))
    n = len(v.trail)
    assert n == 10
    v.feed("host/powertrain", pt(3.0, "d"))
    v.feed("host/aircraft", ac(3.0, 100.5))  # 0.5 m on, but the case changed
    assert len(v.trail) == n + 1 and v.trail[-1].flow_case == "d"


def test_stats_count_losses_by_sequence_and_rates_by_wall_time():
    v = View()
    for i, seq in enumerate([0, 1, 2, 5, 6]):
        v.feed("flightdeck/x/lever/state", lv(i * 0.01, 0.05, seq), wall_s=100.0 + i * 0.01)
    v.reject("flightdeck/x/lever/state")
    s = v.snapshot(now_wall_s=100.05).stats
    st = s["lever/state"]
    assert st["count"] == 5 and st["lost"] == 2 and st["rejected"] == 1
    assert math.isclose(st["rate_Hz"], 5 / 2.0)


def test_rates_drop_old_arrivals_and_read_high_rates_right():
    """A key at 2000 messages a wall second (lever/state at x10) reads 2000 Hz, not the 200 Hz
    of the 400 arrivals kept over the 2 s window; arrivals older than the window no longer
    count (and are dropped)."""
    v = View()
    for i in range(1000):
        v.feed("lever/state", lv(i * 0.005, 0.05, i), wall_s=10.0 + i * 0.0005)
    st = v.stats["lever/state"]
    assert math.isclose(st.rate_Hz(10.5), 2000.0, rel_tol=1e-6)
    for i in range(3):  # then 3 messages over 0.2 s, the flood 5 s before
        v.feed("lever/state", lv(10 + i * 0.1, 0.05, 1000 + i), wall_s=15.0 + i * 0.1)
    assert math.isclose(st.rate_Hz(15.3), 3 / 2.0)
    assert len(st.arrivals_wall_s) == 3
    assert st.rate_Hz(20.0) == 0.0


def test_time_going_back_does_not_clear_only_a_run_start_does():
    """At x10 a host message 1 s of sim time behind (100 ms of wall time) once wiped the plots:
    skew never clears; the host's `start` event (a reset, a new scenario) does."""
    v = View()
    for i in range(50):
        v.feed("host/powertrain", pt(i * 1.0))
        v.feed("host/aircraft", ac(i * 1.0, 100.0 * i))
    epoch = v.trail_epoch
    v.feed("host/powertrain", pt(30.0))  # late, out of order
    v.feed("lever/state", lv(1000.0, 0.05))  # another clock: not the view's time
    s = v.snapshot()
    assert s.t_s == 49.0 and s.trail_epoch == epoch and v.power.total == 50
    v.feed("host/events", Event(t_s=49.5, kind="start", detail="short"))
    v.feed("host/powertrain", pt(49.6))
    s = v.snapshot()
    assert v.power.total == 1 and s.trail == () and s.trail_epoch > epoch
    assert s.scenario == "short" and math.isclose(s.t_s, 49.6)


def test_samples_since_an_index_give_only_the_new_ones():
    v = View()
    for i in range(10):
        v.feed("host/powertrain", pt(i * 1.0))
    ep, start, rows = v.samples("power", v.power.epoch, 7)
    assert ep == v.power.epoch and start == 7 and [r[0] for r in rows] == [7.0, 8.0, 9.0]
    v.clear()
    v.feed("host/powertrain", pt(20.0))
    ep2, start, rows = v.samples("power", ep, 7)  # an old epoch: everything kept, from 0
    assert ep2 != ep and start == 0 and [r[0] for r in rows] == [20.0]


def test_two_publishers_on_one_key_are_counted_apart():
    from cosim.contracts.messages import LeverIntent

    v = View()
    for i in range(5):
        v.feed("lever/intent", LeverIntent(seq=1000 + i, t_s=i, position_m=0.1, source="pilot"))
        v.feed("lever/intent", LeverIntent(seq=3 + i, t_s=i, position_m=0.1, source="web"))
    st = v.snapshot().stats
    assert st["lever/intent (pilot)"]["lost"] == 0 and st["lever/intent (web)"]["lost"] == 0
    assert st["lever/intent (web)"]["count"] == 5


def test_speed_and_end_summary_come_from_the_hosts_events():
    v = View()
    v.feed("host/events", Event(t_s=0.0, kind="start", detail="short"))
    for i in range(100):
        v.feed("host/powertrain", pt(i * 0.1, "a" if i < 60 else "d", soc=0.8 - i * 0.001))
    v.feed("host/events", Event(t_s=5.0, kind="speed", detail="10", value=10.0))
    v.feed("host/events", Event(t_s=9.9, kind="completed", detail="takeoff,climb"))
    s = v.snapshot()
    assert s.speed == 10.0 and s.summary is not None
    # each interval goes to the state at its end, as the host counts its steps
    assert math.isclose(s.summary["flow_time_s"]["a"], 5.9, abs_tol=1e-6)
    assert math.isclose(s.summary["flow_time_s"]["d"], 4.0, abs_tol=1e-6)
    assert math.isclose(s.summary["soc_min_pct"], 70.1, abs_tol=1e-6)


def test_failures_and_events_become_event_lines():
    v = View()
    v.feed("host/powertrain", pt(1.0))
    v.feed("host/powertrain", pt(2.0, failures=("ice",)))
    v.feed("host/events", Event(t_s=2.5, kind="lever_lost", detail="liveliness"))
    v.feed("cmd/fail", Command(t_s=2.6, name="fail", value="generator"))
    ev = v.snapshot().events
    assert any("failure: ice" in e for e in ev)
    assert any("lever_lost liveliness" in e for e in ev)
    assert any("command fail generator" in e for e in ev)


def test_panels_show_the_values_fed():
    v = View()
    v.feed("host/powertrain", pt(1.0, "c", powerd=95e3, failures=("ice",), soc=0.6))
    v.feed("lever/state", lv(1.0, 0.1))
    v.feed("lever/scene", HapticScene(t_s=1.0, cues=("border_bump",)))
    s = v.snapshot()
    assert 'id="soc">60.0 %' in panels.energy_html(s)
    assert 'id="powerd"><span style="">95.0 kW' in panels.energy_html(s)
    flow = panels.power_flow_html(s)
    assert ">c</span>" in flow and "battery drive the motor" in flow
    cues = panels.cues_html(s)
    assert "border_bump" in cues and ">ice</span>" in cues
    assert "lever/state" in panels.bus_html(s)


def test_replay_seek_shows_the_state_at_that_time():
    records = []
    for i in range(600):  # 60 s at 10 Hz, aircraft moving 10 m/s east
        t = i / 10.0
        records.append(("flightdeck/r/host/powertrain", t, pt(t, "a" if t < 30 else "d")))
        records.append(("flightdeck/r/host/aircraft", t, ac(t, 10.0 * t)))
    view = View(trail_step_m=5.0)
    p = Player(records, view, window_s=10.0)
    assert p.start_s == 0.0 and p.duration_s == 59.9
    p.seek(20.0)
    s = view.snapshot()
    assert s.aircraft.east_m == 200.0 and s.powertrain.flow_case == "a"
    assert math.isclose(s.trail[-1].east_m, 200.0, abs_tol=5.0)
    t_power = [r[0] for r in view.power.rows]
    assert 9.85 < min(t_power) < 10.0  # the window before t, and the newest message before it
    p.seek(45.0)
    s2 = view.snapshot()
    assert s2.aircraft.east_m == 450.0 and s2.powertrain.flow_case == "d"
    assert s2.trail_epoch != s.trail_epoch and s2.trail[-1].flow_case == "d"
    p.playing, p.speed = True, 10.0
    p.advance(1.0)  # 10 s of recording
    assert view.snapshot().aircraft.east_m == 550.0


def test_replay_starts_where_every_plot_has_a_sample():
    """A real-time run's lever may join a few steps after the host (its first state at 0.05 s
    here, the host's at 0.01 s): the timeline starts at the lever's first state, so the paused
    replay's first frame draws all four plots (it used to start at 0.01 s with the lever and
    force plots empty until the user pressed play)."""
    records = []
    for i in range(1, 100):
        t = i / 100.0
        records.append(("flightdeck/r/host/powertrain", t, pt(t, "a")))
        records.append(("flightdeck/r/host/aircraft", t, ac(t, 10.0 * t)))
        if i >= 5:
            records.append(("flightdeck/r/lever/state", t, lv(t, 0.05)))
    view = View()
    p = Player(records, view)
    assert p.start_s == 0.05
    assert all(tr.total >= 1 for tr in view.tracks.values()), {
        k: tr.total for k, tr in view.tracks.items()
    }
    p.seek(0.0)  # clamped to the start: never a frame without the lever
    assert view.lever_track.total == 1 and view.force.total == 1


def test_the_page_says_why_the_lever_does_not_follow():
    from cosim.contracts.messages import Friction, LeverIntent

    v = View()
    v.feed("lever/scene", HapticScene(t_s=1.0, friction=Friction(), cues=("power_wall",)))
    v.feed("lever/intent", LeverIntent(t_s=1.0, position_m=0.075, source="web"))
    v.feed("lever/state", lv(1.0, 0.0971))  # 22 mm above the intent, not moving
    why = panels.lever_why(v.snapshot())
    # force_ref +4 N pushes up; going down the hand must beat it and the 10.2 N stiction
    assert "power_wall" in why and "14.2 N down" in why and "22.1 mm short" in why
    v.feed("lever/state", lv(1.1, 0.0755))
    assert panels.lever_why(v.snapshot()) == ""


def test_end_summary_panel_shows_the_figures():
    v = View()
    v.feed("host/events", Event(t_s=0.0, kind="start", detail="short"))
    v.feed("host/powertrain", pt(0.0, soc=0.9))
    v.feed("host/powertrain", pt(10.0, "c", soc=0.8))
    v.feed("host/events", Event(t_s=10.0, kind="lever_lost"))
    assert 'id="summary"' in panels.summary_html(v.snapshot())
    v.feed("host/events", Event(t_s=10.0, kind="time_limit", detail="10 s"))
    h = panels.summary_html(v.snapshot())
    assert "time limit 10 s" in h and "c: 10 s" in h and 'id="summary-losses">1<' in h
    assert "80.0 / 80.0 %" in h


def _frame(t, run=1, seq=0, soc=0.8, reads=()):
    from cosim.contracts.messages import ObserverFrame

    return ObserverFrame(
        seq=seq, t_s=t, run=run, aircraft=ac(t, 0.0), powertrain=pt(t, soc=soc),
        state=lv(t, 0.05, seq=seq), host_reads=reads,
    )  # fmt: skip


def test_the_hosts_reads_in_a_frame_are_lines_of_their_own():
    v = View()
    v.feed("host/observer", _frame(1.0, reads=(("lever/state", 1000, 3),)), wall_s=10.0)
    v.feed("host/observer", _frame(1.1, seq=1, reads=(("lever/state", 1400, 3),)), wall_s=11.0)
    st = v.snapshot(now_wall_s=11.0).stats
    line = st["lever/state (read by the host)"]
    assert line["count"] == 1400 and line["rejected"] == 3 and line["lost"] == -1
    assert line["rate_Hz"] == pytest.approx(400.0)  # received a wall second
    assert st["lever/state (in host/observer)"]["lost"] == -1
    assert st["host/observer"]["count"] == 2 and st["host/observer"]["lost"] == 0


def test_the_summary_takes_the_frames_of_the_last_steps_read_after_the_end():
    """The mission's end event is read first in its pass; the frames of its last steps come
    after it: the summary is worked out again with them (the final SoC is the last frame's)."""
    v = View()
    v.feed("host/events", Event(t_s=0.0, kind="start", detail="default", value=1.0))
    v.feed("host/observer", _frame(0.0, soc=0.9))
    v.feed("host/events", Event(t_s=40.0, kind="time_limit", detail="40 s"))
    v.feed("host/observer", _frame(40.0, seq=1, soc=0.7))
    s = v.snapshot().summary
    assert s["soc_final_pct"] == pytest.approx(70.0) and s["sim_time_s"] == pytest.approx(40.0)


def test_a_start_value_that_is_no_run_number_drops_no_frame():
    """A peer's malformed start event (value inf, NaN, -1, 1e30, 2.5): taken as no number (0),
    so every frame is still shown, and feed never raises."""
    for bad in (math.inf, math.nan, -1.0, 1e30, 2.5):
        v = View()
        v.feed("host/events", Event(t_s=0.0, kind="start", value=bad))
        v.feed("host/observer", _frame(0.5, run=1))
        assert v.frames_dropped == 0 and v.snapshot().powertrain is not None, bad


def test_a_new_host_process_is_followed_though_its_runs_start_again_at_1():
    """After a host that reached run 3, a new host's frames (run 1, seq from 0 again) are
    shown: its seq going back, or the old host's liveliness gone, says it is another host."""
    for how in ("seq", "liveliness"):
        v = View()
        v.feed("host/events", Event(t_s=0.0, kind="start", value=3.0))
        v.feed("host/observer", _frame(50.0, run=3, seq=900))
        if how == "liveliness":
            v.set_peer("host", True)
            v.set_peer("host", False)
            v.feed("host/observer", _frame(0.5, run=1, seq=950))  # (seqs happen to be higher)
        else:
            v.feed("host/observer", _frame(0.5, run=1, seq=0))
        assert v.frames_dropped == 0 and v.snapshot().powertrain.t_s == 0.5, how
        v.feed("host/observer", _frame(0.6, run=2, seq=951))
        v.feed("host/observer", _frame(0.7, run=1, seq=952))  # an older run than the newest
        assert v.frames_dropped == 1, how
