"""Issue 15 on the bus: decodable but invalid messages on every key a run reads are counted by
reason (host and lever controller) and the run completes; cmd/scenario cannot reach the file
system; a forged liveliness token cannot make lockstep crawl (exit 3)."""

from __future__ import annotations

import os
import resource
import signal
import threading
import time

import msgspec
import pytest

from cosim.bus import BusConfig, open_bus
from cosim.contracts import messages
from cosim.contracts.messages import Command, HapticScene, LeverIntent, LeverState
from cosim.host import control, links, mission
from cosim.host.recording import read_recording
from tests.conftest import free_port
from tests.cosim.busutil import wait_for
from tests.cosim.test_recording import _state as _recorded_state

pytestmark = pytest.mark.bus

SENT = {  # (key part, reason fragment) -> how many
    ("cmd/*", "unknown command name"): 200,
    ("cmd/fail", "command name differs from its key"): 100,
    ("cmd/cues", "unknown or out-of-range value"): 100,
    ("cmd/cues", "a second source|seq not after"): 100,  # both publishers count from 0
    ("lever/intent", "is not the web's"): 150,
    ("lever/intent", "not enabled by this run"): 150,
    ("lever/state", "a second source"): 100,
    ("lever/scene", "unknown cue name"): 50,
    ("cmd/speed", "unknown or out-of-range value"): 50,
}
assert sum(SENT.values()) == 1000


def _reasons(keys: dict, part: str) -> dict[str, int]:
    for k, v in keys.items():
        if k.endswith("/" + part):
            return v.get("reasons", {})
    return {}


def _count(reasons: dict[str, int], fragments: str) -> int:
    """Messages refused for a reason holding one of the |-separated fragments."""
    return sum(n for r, n in reasons.items() if any(f in r for f in fragments.split("|")))


def _host_counted(host_bus: list, done, timeout_s: float = 60.0, pump=None) -> bool:
    """Until `done(keys)` holds for the host's own counts (its bus's statistics, read in this
    process): the run may end only once what was sent has arrived (it is 0.8 s of wall time
    at x10; messages still in flight then would be missing from its summary). `pump`: the
    real-time link's, called meanwhile from the host's thread (the link reads the lever's
    states and scenes at each exchange, as a paused host's pump does)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pump is not None:
            pump()
        if done(host_bus[0].stats.snapshot()["keys"]):
            return True
        time.sleep(0.01)  # polling interval of this wait
    return False


RECEIVED = {  # key part -> messages the attacker sends it before the flight
    "cmd/*": 200, "cmd/fail": 100, "cmd/cues": 200, "cmd/speed": 50, "cmd/scenario": 4,
    "lever/intent": 300,
}  # fmt: skip


def _received(keys: dict, part: str) -> int:
    return sum(v.get("received", 0) for k, v in keys.items() if k.endswith("/" + part))


def test_a_thousand_decodable_invalid_messages_are_counted_by_reason_and_the_run_completes(
    tmp_path, monkeypatch
):
    """Real time at 10x (the lever/state gate and the lever controller's cmd/speed are real-time
    paths): 1,000 messages that decode but mean nothing valid, each counted by its reason."""
    attackers: list = []
    sent_during = threading.Event()
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    host_bus: list = []  # the host's Bus, to wait on its own counts
    real_open = control.open_host_bus

    def capture(*args, **kwargs):
        bus, endpoint = real_open(*args, **kwargs)
        host_bus.append(bus)
        return bus, endpoint

    monkeypatch.setattr(control, "open_host_bus", capture)
    links: list = []  # the host's real-time link, to read what waits for it
    real_start = control.start

    def start_capture(*args, **kwargs):
        run = real_start(*args, **kwargs)
        links.append(run.link)
        return run

    monkeypatch.setattr(control, "start", start_capture)

    def on_start(info: dict) -> None:
        atk = open_bus(BusConfig(run=info["run"], connect=(info["bus_endpoint"],)))
        attackers.append(atk)
        # linked to the host and to the lever controller (peers do not forward for each
        # other: until gossip links the lever, what is put for it is lost, although the
        # host's subscription already matches)
        assert wait_for(lambda: len(atk.session.info.peers_zid()) >= 2, 30.0)
        k = atk.keys
        pubs = {}
        for key, kind in (
            (k.cmd("zz"), Command), (k.cmd("fail"), Command), (k.cmd("cues"), Command),
            (k.cmd("speed"), Command), (k.cmd("scenario"), Command), (k.intent, LeverIntent),
            (k.state, LeverState), (k.scene, HapticScene),
        ):  # fmt: skip
            pubs[key] = atk.publisher(key, kind, reliable=True)
            assert pubs[key].wait_matching(30.0)
        cues2 = atk.publisher(k.cmd("cues"), Command, reliable=True)
        for i in range(200):  # 200 distinct unknown names: no counter or channel a name
            atk.publisher(k.cmd(f"x{i}"), Command, reliable=True).put(Command(name=f"x{i}"))
        for _ in range(100):
            pubs[k.cmd("fail")].put(Command(name="pause"))
        for _ in range(100):  # two sources on cmd/cues, interleaved: the second refused
            pubs[k.cmd("cues")].put(Command(name="cues", value="sideways"))
            cues2.put(Command(name="cues", value="off"))
        for _ in range(50):
            pubs[k.cmd("speed")].put(Command(name="speed", value="warp"))
        for _ in range(150):
            pubs[k.intent].put(LeverIntent(position_m=0.0, source="pilot"))
            pubs[k.intent].put(LeverIntent(position_m=0.0, source="web"))
        for value in ("/dev/zero", str(fifo), "/etc/shadow", "../x"):
            pubs[k.cmd("scenario")].put(Command(name="scenario", value=value))
        # before the flight (the host waits for on_start): every message above received by
        # the host (counted on arrival; a refusal by value follows when its loop applies it)
        assert _host_counted(
            host_bus, lambda keys: all(_received(keys, p) >= n for p, n in RECEIVED.items())
        ), host_bus[0].stats.snapshot()["keys"]

    def forge(step, t_s, ac, pt, scene, lever) -> None:
        if step != 40 or sent_during.is_set():
            return
        atk = attackers[0]
        k = atk.keys
        states = atk.publisher(k.state, LeverState, reliable=True)  # its exact count is asserted
        for i in range(100):  # its own seq sequence, far from the device's
            st = msgspec.structs.replace(_recorded_state(0), seq=10**6 + i, t_s=t_s)
            states.put_raw(messages.encode(st))
        pub = atk.publisher(k.scene, HapticScene, reliable=True)
        for _ in range(50):
            pub.put(HapticScene(cues=("warp_drive",)))
        # in flight (on the host's thread: the run waits here), until the host counted them
        during = {(p, f): n for (p, f), n in SENT.items() if p in ("lever/state", "lever/scene")}
        assert _host_counted(  # refused as the link reads them
            host_bus,
            lambda keys: all(_count(_reasons(keys, p), f) >= n for (p, f), n in during.items()),
            pump=links[0].pump,
        ), host_bus[0].stats.snapshot()["keys"]
        sent_during.set()

    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    try:
        r = mission.run_mission(
            "short", mode="realtime", speed=10.0, max_time_s=8.0, on_start=on_start,
            observer=forge, record=tmp_path / "r.mcap", listen=f"tcp/127.0.0.1:{free_port()}",
        )  # fmt: skip
    finally:
        for a in attackers:
            a.close()
    s = r.summary
    assert s["sim_time_s"] >= 7.99 and sent_during.is_set()
    keys = s["bus"]["messages"]["keys"]
    for (part, fragment), n in SENT.items():
        got = _count(_reasons(keys, part), fragment)
        assert got == n, (part, fragment, got, _reasons(keys, part))
    assert not any(k.split("/")[-1].startswith("x") for k in keys)  # unknown names: cmd/*
    lever = s["bus"]["lever_controller"]["keys"]
    assert _count(_reasons(lever, "cmd/speed"), "not in [0.01, 1000]") == 50
    # cmd/scenario: refused, responsive (the run completed), memory flat, no path on the bus
    assert _count(_reasons(keys, "cmd/scenario"), "not a scenario it may load") == 4
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0 < 300 * 1024
    refusals = [e.detail for e in r.events if e.kind == "command_rejected"]
    scen = [d for d in refusals if d.startswith("scenario")]
    assert len(scen) == 4 and not any(p in d for d in scen for p in ("/etc", "/dev", str(tmp_path)))
    kinds = {e.kind for e in r.events}
    assert {"intent_refused", "command_refused", "second_command_source"} <= kinds
    assert "second_state_source" in kinds and "pilot" not in kinds  # nobody took the lever
    recorded = {k for k, _, _ in read_recording(tmp_path / "r.mcap")}
    assert not any("/cmd/x" in k or k.endswith("cmd/zz") for k in recorded)
    # the forged states were never flown: every recorded state is of the simulated device
    states = [m for k, _, m in read_recording(tmp_path / "r.mcap") if k.endswith("lever/state")]
    assert states and all(m.seq < 10**6 for m in states)


def test_a_forged_lever_token_cannot_make_lockstep_crawl(tmp_path, monkeypatch):
    """The lever controller dies while a second process holds alive/lever: no 2 s wait a step;
    the run stops with exit 3 once the lever has been silent for the lockstep limit."""
    monkeypatch.setattr(links, "LOCKSTEP_LOST_S", 3.0)
    held: list = []

    def on_start(info: dict) -> None:
        held.append(open_bus(BusConfig(run=info["run"], connect=(info["bus_endpoint"],))))
        held.append(info["lever_pid"])

    def forge() -> None:
        time.sleep(0.5)  # pacing: the real token's loss is seen first, as in the issue
        held[0].token("lever")  # forged: the real lever's key

    def kill_at(step, *_):
        if step == 50:
            os.kill(held[1], signal.SIGKILL)
            threading.Thread(target=forge, daemon=True).start()

    rec = tmp_path / "r.mcap"
    try:
        with pytest.raises(links.LeverLostError) as exc:
            mission.run_mission(
                "short", mode="lockstep", max_time_s=600.0, on_start=on_start, observer=kill_at,
                record=rec,
            )  # fmt: skip
    finally:
        for a in held[:1]:
            a.close()
    assert exc.value.exit_code == 3 and "token is held" in str(exc.value)
    silent = [t for k, t, m in read_recording(rec) if k.endswith("host/events")
              and m.kind == "lever_token_silent"]  # fmt: skip
    assert len(silent) == 1
    # one full reply wait (2 s): the steps after it glance (50 ms) until the limit, where a
    # crawl of 2 s a step would fly none in the ~0.5 s left
    times = [t for k, t, _ in read_recording(rec) if k.endswith("host/powertrain")]
    assert sum(1 for t in times if t > silent[0]) >= 3
