"""The mission over the bus: `cosim lever` in a subprocess, lockstep equal to in-process, real time at a speed factor."""

from __future__ import annotations

import pytest

from cosim.host.mission import run_mission
from cosim.host.recording import read_recording
from tests.conftest import free_port

pytestmark = [pytest.mark.bus, pytest.mark.slow]


def _own_port() -> str:
    """A loopback endpoint of the test's own (a real-time host otherwise takes 7447 when free:
    two such tests at once on the xdist workers raced for it)."""
    return f"tcp/127.0.0.1:{free_port()}"


LINK_EVENTS = {"lever_link_up", "lever_link_down"}


def _messages(path):
    """Every recorded message but the bus link's own events, keyed without the run id."""
    out = []
    for k, t, m in read_recording(path):
        kind = k.split("/", 2)[2]
        if kind == "host/events" and m.kind in LINK_EVENTS:
            continue
        out.append((kind, t, m))
    return out


@pytest.mark.parallel  # lockstep judges no timing: beside other tests in ./test (docs/testing.md)
def test_lockstep_short_mission_completes_and_equals_in_process(tmp_path):
    """Slow: the short mission twice, in lockstep with a lever process and in process."""
    lock = run_mission("short", mode="lockstep", record=tmp_path / "lock.mcap", run_id="e-lock")
    proc = run_mission("short", mode="in-process", record=tmp_path / "inproc.mcap")
    a, b = lock.summary, proc.summary
    # the link's own story first: a lever lost or silent for a step (starved past the link's
    # reply timeout) flies that step on the fail-safe, so the runs may then differ
    link = [(e.t_s, e.kind, e.detail) for e in lock.events if e.kind.startswith("lever_")]
    assert a["completed"] and a["phases_reached"] == b["phases_reached"], link
    for k in (
        "sim_time_s",
        "soc_end",
        "soc_min",
        "fuel_used_kg",
        "force_rms_error_N",
        "time_in_flow_case_s",
        "time_in_cue_s",
    ):
        assert a[k] == b[k], (k, link)
    # the same recording, message for message (the bus link's up/down events aside)
    lock_msgs = _messages(tmp_path / "lock.mcap")
    assert lock_msgs == _messages(tmp_path / "inproc.mcap")
    assert {k for k, _, _ in lock_msgs} >= {"host/powertrain", "lever/state", "lever/scene"}
    assert a["bus"]["rejections"] == 0 and a["bus"]["peer_losses"] == 0
    assert a["bus"]["messages"]["keys"]["flightdeck/e-lock/lever/reply"]["received"] > 0


def test_realtime_short_mission_at_a_speed_factor_completes():
    """Slow: the short mission in real time (at a speed factor) with a lever process."""
    r = run_mission("short", mode="realtime", speed=10.0, run_id="e-rt", listen=_own_port())
    s = r.summary
    assert s["completed"], s
    # its clock started once the lever's state would be flown: the first step flew the lever,
    # not the fail-safe (before: `lever_lost` at 0.0 s in every real-time run)
    link = [(e.t_s, e.kind) for e in r.events if e.kind.startswith("lever_")]
    assert link[:1] == [(0.0, "lever_link_up")], link
    assert s["phases_reached"] == ["takeoff", "climb", "cruise", "descent", "approach"]
    # paced by the wall clock: at 10x, 136 s of flight take over 13 s
    assert s["wall_time_s"] >= s["sim_time_s"] / 10.0 * 0.9
    for case in ("a", "c", "e"):  # (1 of 12 under the flake hunt's hogs had one at 0.0 s)
        assert s["time_in_flow_case_s"][case] > 0, (case, s["time_in_flow_case_s"], s)


def test_realtime_recording_keeps_a_scene_only_when_its_content_changes(tmp_path):
    """The lever stamps every scene it sends with a new seq; the recording compares content.

    Slow: a mission of up to 40 s (x10 real time) with a lever process."""
    import msgspec

    seen = []

    def observer(step, t_s, aircraft, powertrain, scene, lever):
        if scene is not None:
            seen.append(scene)

    rec = tmp_path / "rt.mcap"
    run_mission(
        "short",
        mode="realtime",
        listen=_own_port(),
        speed=10.0,
        max_time_s=40.0,
        run_id="e-rt-scenes",
        record=rec,
        observer=observer,
    )

    def content(scene):  # independent of the host's own rule: the scene with seq and time zeroed
        return msgspec.structs.replace(scene, seq=0, t_s=0.0)

    changes = [s for i, s in enumerate(seen) if i == 0 or content(s) != content(seen[i - 1])]
    recorded = [m for k, _, m in read_recording(rec) if k.endswith("/lever/scene")]
    assert len(changes) >= 2, "the run should meet more than one scene"
    assert [content(m) for m in recorded] == [content(s) for s in changes]
    # the ablation: a rule on seq would have recorded every stamped scene, far more
    assert len({s.seq for s in seen}) > 2 * len(changes)


def test_run_control_and_virtual_lever_from_the_bus():
    """What the web view sends (cmd/fail, cmd/cues, a web LeverIntent) reaches the host.

    Slow: a mission of up to 40 s (x10 real time) with a lever process."""
    import threading
    import time

    from cosim.bus import BusConfig, open_bus
    from cosim.contracts.messages import Command, LeverIntent

    done = threading.Event()

    def operator(info):
        # set up here, before the flight (the host waits for on_start): from a thread, the
        # session and its matching could take longer than the run's 4 s on a loaded machine
        bus = open_bus(BusConfig(run="e-ctl", connect=(info["bus_endpoint"],)))
        k = bus.keys
        fail = bus.publisher(k.cmd("fail"), Command, reliable=True)
        cues = bus.publisher(k.cmd("cues"), Command, reliable=True)
        intent = bus.publisher(k.intent, LeverIntent)
        # the host's subscriptions reached this session: nothing put is lost
        assert fail.wait_matching(30.0) and cues.wait_matching(30.0)
        assert intent.wait_matching(30.0)
        fail.put(Command(name="fail", value="ice"))
        cues.put(Command(name="cues", value="off"))

        def go():
            with bus:
                for _ in range(20):
                    intent.put(LeverIntent(position_m=0.05, source="web"))
                    time.sleep(0.05)  # pacing: a hand on the web lever for a second
                done.wait(20)

        threading.Thread(target=go, daemon=True).start()

    scenes = []
    try:
        r = run_mission(
            "short",
            mode="realtime",
            listen=_own_port(),
            speed=10.0,
            max_time_s=40.0,
            run_id="e-ctl",
            web_lever=True,  # the virtual lever takes the lever only when the run enables it
            on_start=operator,
            observer=lambda *a: scenes.append(a[4]),
        )
    finally:
        done.set()
    kinds = {(e.kind, e.detail) for e in r.events}
    assert ("failure", "ice (command)") in kinds
    assert ("cues", "off") in kinds
    assert any(k == "pilot" and d.startswith("web") for k, d in kinds)
    assert scenes[-1].cues == ()  # cues off: the neutral scene


def test_lever_killed_mid_run_the_host_flies_on_fail_safe(tmp_path):
    """kill -9 of `cosim lever`: the host flags it, holds and ramps the demand, and carries on.

    Slow: a mission of up to 60 s (x10 real time) with a lever process."""
    import os
    import signal
    import threading

    from cosim.bus import BusConfig, open_bus
    from cosim.contracts.messages import PowertrainState

    killed = {}

    def killer(info):
        # subscribed before the flight (the host waits for on_start), not from a thread that
        # could come after the run's 6 s on a loaded machine
        bus = open_bus(BusConfig(run="e-kill", connect=(info["bus_endpoint"],)))
        sub = bus.queue(bus.keys.powertrain, PowertrainState, 256)

        def go():
            import time

            # mid-run: once the host has published its powertrain at 5 s of simulated time
            with bus:
                deadline = time.monotonic() + 60.0
                while time.monotonic() < deadline:
                    m = sub.get(1.0)
                    if m is not None and m.t_s >= 5.0:
                        os.kill(info["lever_pid"], signal.SIGKILL)
                        killed["t"] = m.t_s
                        return

        threading.Thread(target=go, daemon=True).start()

    rec = tmp_path / "kill.mcap"
    r = run_mission(
        "short",
        mode="realtime",
        listen=_own_port(),
        speed=10.0,
        max_time_s=60.0,
        run_id="e-kill",
        on_start=killer,
        record=rec,
    )
    kinds = [e.kind for e in r.events]
    assert "t" in killed
    assert "lever_lost" in kinds and "failsafe_ramp" in kinds
    assert r.summary["bus"]["peer_losses"] >= 1
    assert r.summary["sim_time_s"] == pytest.approx(60.0)  # the host carried on to the limit
    recorded = {m.kind for k, _, m in read_recording(rec) if k.endswith("host/events")}
    assert {"lever_lost", "failsafe_ramp"} <= recorded


@pytest.mark.parallel  # lockstep judges no timing: beside other tests in ./test (docs/testing.md)
def test_a_lever_controller_that_cannot_start_is_reported_at_once():
    """Slow: starts a lever controller process that must fail on its own."""
    from cosim.contracts.errors import UserError
    from cosim.host.scenario import load_scenario

    sc = load_scenario("short").replace(hand="z")  # the lever process rejects the hand set
    with pytest.raises(UserError, match=r"did not come up.*hand"):
        run_mission(sc, mode="lockstep", run_id="e-bad")


def test_reset_and_scenario_choice_from_the_bus_start_over(tmp_path):
    """cmd/reset flies the scenario again and cmd/scenario another one, time carrying on.

    Slow: missions of up to 25 s (x10 real time) with a lever process."""
    import threading
    import time

    from cosim.bus import BusConfig, open_bus
    from cosim.contracts.messages import Command, Event, PowertrainState

    done = threading.Event()

    def operator(info):
        # set up before the flight (the host waits for on_start): from a thread, the session
        # and its matching could take longer than the run's 2.5 s on a loaded machine; the
        # subscriptions are declared before the commands go, on the same link, so the host
        # knows them when it answers
        bus = open_bus(BusConfig(run="e-reset", connect=(info["bus_endpoint"],)))
        events = bus.queue(bus.keys.events, Event, 256)
        flying = bus.queue(bus.keys.powertrain, PowertrainState, 1024)
        reset = bus.publisher(bus.keys.cmd("reset"), Command, reliable=True)
        scen = bus.publisher(bus.keys.cmd("scenario"), Command, reliable=True)
        assert reset.wait_matching(30.0) and scen.wait_matching(30.0)
        scen.put(Command(name="scenario", value="nosuch"))  # rejected, run goes on

        def go():
            with bus:
                # the reset once the first run has flown a little (its start at 0 s and the
                # reset's start must differ), seen by the host's own powertrain stamps
                deadline = time.monotonic() + 60.0
                while time.monotonic() < deadline:
                    pt = flying.get(1.0)
                    if pt is not None and pt.t_s >= 0.5:
                        break
                reset.put(Command(name="reset"))
                # the scenario choice only once the reset has started the run again
                deadline = time.monotonic() + 60.0
                while time.monotonic() < deadline:
                    e = events.get(1.0)
                    if e is not None and e.kind == "start" and e.t_s > 0.0:  # not the first
                        break
                scen.put(Command(name="scenario", value="default"))
                done.wait(20)

        threading.Thread(target=go, daemon=True).start()

    rec = tmp_path / "reset.mcap"
    try:
        r = run_mission(
            "short",
            mode="realtime",
            listen=_own_port(),
            speed=10.0,
            max_time_s=25.0,
            run_id="e-reset",
            on_start=operator,
            record=rec,
        )
    finally:
        done.set()
    starts = [e for e in r.events if e.kind == "start"]
    assert [e.detail for e in starts] == ["short", "short", "default"]
    assert starts[0].t_s < starts[1].t_s < starts[2].t_s  # the clock carries on
    assert any(e.kind == "command_rejected" and "nosuch" in e.detail for e in r.events)
    assert r.summary["sim_time_s"] == pytest.approx(25.0)  # the last run, to its time limit
    times = [t for k, t, _ in read_recording(rec) if k.endswith("host/powertrain")]
    assert times == sorted(times)
