"""End to end: a mission with the lever controller in its own process, in lockstep over the
bus, records exactly what the in-process run records; the real-time run reports its lag."""

from __future__ import annotations

import contextlib
import itertools

import pytest

from cosim.host.recording import read_recording
from tests.conftest import free_port

pytestmark = pytest.mark.bus

mission = pytest.importorskip("cosim.host.mission")

LINK_EVENTS = {"start", "lever_link_up", "lever_link_down"}
"""Events that name the wiring (the mode) rather than the flight."""


def _messages(path):
    for key, t_s, msg in read_recording(path):
        if key.endswith("host/events") and msg.kind in LINK_EVENTS:
            continue
        yield key, t_s, msg


@pytest.mark.parallel  # lockstep judges no timing: beside other tests in ./test (docs/testing.md)
def test_lockstep_recording_equals_in_process(tmp_path):
    a, b = tmp_path / "in-process.mcap", tmp_path / "lockstep.mcap"
    ra = mission.run_mission("short", mode="in-process", record=a, max_time_s=4.0)
    rb = mission.run_mission("short", mode="lockstep", record=b, max_time_s=4.0)
    n = 0
    for x, y in itertools.zip_longest(_messages(a), _messages(b)):
        assert x == y, f"message {n}: in-process {x} != lockstep {y}"
        n += 1
    assert n > 1000  # 4 s at 100 Hz on four keys, plus the aircraft at 30 Hz
    assert rb.summary["bus"]["rejections"] == 0
    assert ra.summary["sim_time_s"] == rb.summary["sim_time_s"]


@pytest.mark.parallel  # lockstep judges no timing: beside other tests in ./test (docs/testing.md)
def test_lockstep_with_custom_cue_settings_equals_in_process(tmp_path):
    """Non-default cue parameters and lever map reach `cosim lever` (the controller's spec): the
    lockstep recording is the in-process one message by message, and the scenes carry the
    custom friction levels, not the defaults (battery depleting 10 N, ICE only 4 N)."""
    from lever.cues import CueParams
    from lever.mapping import PowerLeverMap

    cues = CueParams(friction_high_N=12.0, return_force_N=18.0, friction_low_N=3.0)
    lmap = PowerLeverMap(max_power_W=190e3)
    a, b = tmp_path / "in-process.mcap", tmp_path / "lockstep.mcap"
    kw = {"cue_params": cues, "lever_map": lmap, "max_time_s": 6.0}
    mission.run_mission("short", mode="in-process", record=a, **kw)
    mission.run_mission("short", mode="lockstep", record=b, **kw)
    n = 0
    for x, y in itertools.zip_longest(_messages(a), _messages(b)):
        assert x == y, f"message {n}: in-process {x} != lockstep {y}"
        n += 1
    assert n > 1000
    scenes = [m for k, _, m in _messages(b) if k.endswith("lever/scene")]
    frictions = {s.friction.coulomb_N for s in scenes if s.friction is not None}
    assert 12.0 in frictions and 10.0 not in frictions and 4.0 not in frictions, frictions
    assert frictions <= {cues.friction_high_N, cues.friction_low_N, cues.friction_very_low_N, 5.0}


def test_realtime_mission_reports_lag(tmp_path):
    r = mission.run_mission(
        "short", mode="realtime", speed=1.0, max_time_s=1.5, listen=f"tcp/127.0.0.1:{free_port()}"
    )
    bus = r.summary["bus"]
    assert bus["rejections"] == 0
    link = bus["link"]
    assert link["mode"] == "realtime" and "lag_p50_ms" in link


def _why(proc, err_path) -> str:
    """What a lever controller that did not come up said (its exit code, its stderr)."""
    return f"the new lever controller (exit {proc.poll()}) said: {err_path.read_text()!r}"


def test_lever_killed_stopped_and_restarted_while_a_mission_runs(tmp_path):
    """kill -9 of the lever controller mid-mission, a new one started, then SIGSTOP/SIGCONT:
    the host flies on through the fail-safe and takes each lever back, without a restart."""
    import os
    import signal
    import subprocess

    import psutil

    from cosim.bus import BusConfig, open_bus
    from tests.cosim.busutil import LEVER_UP_S, lever_cmd, stop

    info: dict = {}
    seen: list[tuple[int, bool]] = []
    started: list[subprocess.Popen] = []
    watch_bus = []

    def lever_pid() -> int:
        kids = psutil.Process().children(recursive=True)
        pids = [p.pid for p in kids if "lever" in " ".join(p.cmdline())]
        assert len(pids) == 1, pids
        return pids[0]

    def on_start(i: dict) -> None:
        info.update(i)
        bus = open_bus(BusConfig(run=i["run"], connect=(i["bus_endpoint"],)))
        watch_bus.append((bus, bus.watch("lever")))

    def observer(step, t_s, aircraft, powertrain, scene, lever) -> None:
        seen.append((step, lever is not None))
        _, watch = watch_bus[0]
        if step == 100:
            os.kill(lever_pid(), signal.SIGKILL)
            assert watch.wait_lost(10.0)
        elif step == 180:  # a new lever controller: the host must take it back
            cmd = lever_cmd(info["bus_endpoint"], info["run"], "--mode", "lockstep")
            with open(tmp_path / "lever.err", "w") as err:
                started.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err))
            assert watch.wait_alive(LEVER_UP_S), _why(started[0], tmp_path / "lever.err")
        elif step == 300:
            started[0].send_signal(signal.SIGSTOP)
        elif step == 340:
            started[0].send_signal(signal.SIGCONT)
            assert watch.wait_alive(LEVER_UP_S)

    try:
        r = mission.run_mission(
            "short", mode="lockstep", max_time_s=5.0, observer=observer, on_start=on_start
        )
    finally:
        for p in started:
            stop(p)
        for bus, _ in watch_bus:
            bus.close()
    kinds = [e.kind for e in r.events]
    assert kinds.count("lever_lost") == 2, kinds
    assert kinds.count("lever_back") == 2, kinds
    assert "failsafe_ramp" in kinds
    ok = dict(seen)
    assert ok[99] and not ok[101]
    assert not any(ok[k] for k in range(101, 180))  # no state while no lever runs
    # each lever taken back: from the first step it answers, every step until the next fault
    # (order, not a count of steps: lockstep steps without a lever take no wall time, so how
    # many pass before the host's link sees the new token is the machine's; 20 did not, once)
    back = [min((k for k in ok if k > after and ok[k]), default=None) for after in (180, 340)]
    assert back[0] is not None and back[0] < 300, back
    assert all(ok[k] for k in range(back[0], 300)), back
    assert back[1] is not None and all(ok[k] for k in range(back[1], max(ok) + 1)), back
    assert r.summary["sim_time_s"] >= 4.99  # the mission flew on


@pytest.mark.parallel  # lockstep, counts only (docs/testing.md)
def test_mission_host_counts_every_bad_payload_on_its_subscriptions():
    """The host of a mission also reads cmd/* (run control) and lever/intent (web pilot):
    1,000 bad payloads on each, the mission flies on, each one counted."""
    from cosim.bus import BusConfig, open_bus
    from cosim.contracts.messages import Command, LeverIntent
    from tests.cosim.test_bus_fuzz import N, bad_payloads

    EXAMPLE_CMD = Command(name="fail", value="ice")
    keys: dict[str, str] = {}
    attackers = contextlib.ExitStack()

    def on_start(info: dict) -> None:
        # the attacker stays connected until the run has ended (closing it at once could drop
        # what is still queued): the summary then counts whatever reached the host
        atk = attackers.enter_context(
            open_bus(BusConfig(run=info["run"], connect=(info["bus_endpoint"],)))
        )
        keys["cmd"], keys["intent"] = atk.keys.cmd("fail"), atk.keys.intent
        for key, kind in ((keys["cmd"], Command), (keys["intent"], LeverIntent)):
            pub = atk.publisher(key, kind, reliable=True)
            assert pub.wait_matching(30.0)
            for p in bad_payloads(kind, N, 5, example=EXAMPLE_CMD if kind is Command else None):
                pub.put_raw(p)

    with attackers:
        r = mission.run_mission("short", mode="lockstep", max_time_s=2.0, on_start=on_start)
    per_key = r.summary["bus"]["messages"]["keys"]
    assert per_key[keys["cmd"]]["rejected"] == N
    assert per_key[keys["intent"]]["rejected"] == N
    assert r.summary["sim_time_s"] >= 1.99
