"""cosim.bus: loopback-only config, keys, typed pub/sub with rejection counts, liveliness, queries."""

from __future__ import annotations

import json
import threading
import time

import pytest

from cosim import bus
from cosim.contracts.errors import ParameterError, UserError
from cosim.contracts.messages import DeviceInfo, Event, LeverState, LeverStep, PowertrainState
from tests.conftest import free_port
from tests.cosim.busutil import START_S


def state(x_m: float) -> LeverState:
    return LeverState(
        position_m=x_m, velocity_m_s=0.0, force_meas_N=1.0, force_ref_N=2.0, motor_force_N=3.0
    )


def wait_for(pred, timeout_s: float = 10.0) -> bool:
    """Poll `pred` until it holds or the (generous) deadline passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.005)  # polling interval of this wait, not a wait of its own
    return pred()


def subscriptions_reached(sub_side: bus.Bus, pub_side: bus.Bus, timeout_s: float = 10.0) -> bool:
    """True once `pub_side` has seen every subscription `sub_side` declared so far.

    One more subscriber on a probe key, declared last: Zenoh carries a session's declarations
    in order over the link, so when the probe matches, every earlier subscription has arrived.
    """
    key = f"{sub_side.keys.prefix}/probe"
    probe = sub_side.latest(key, Event)
    pub = pub_side.publisher(key, Event)
    try:
        return pub.wait_matching(timeout_s)
    finally:
        pub.undeclare()
        probe.undeclare()


@pytest.fixture
def pair():
    """Two peer sessions on a free loopback port (tests taking it are marked bus)."""
    port = free_port()
    a = bus.BusConfig(run="t1", listen=(f"tcp/127.0.0.1:{port}",))
    b = bus.BusConfig(run="t1", connect=(f"tcp/127.0.0.1:{port}",))
    with bus.open_bus(a) as A, bus.open_bus(b) as B:
        yield A, B


def test_default_config_stays_on_loopback():
    conf = bus.BusConfig().zenoh_config()
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("mode")) == "peer"
    assert json.loads(conf.get_json("transport/link/tx/lease")) == bus.DEFAULT_LEASE_MS


def test_options_reach_the_zenoh_config():
    cfg = bus.BusConfig(
        mode="router",
        listen=("tcp/127.0.0.1:7000",),
        connect=("tcp/10.0.0.2:7447", "tcp/10.0.0.3:7447"),
        lease_ms=250,
        keep_alive=5,
    )
    conf = cfg.zenoh_config()
    assert json.loads(conf.get_json("mode")) == "router"
    assert json.loads(conf.get_json("connect/endpoints")) == [
        "tcp/10.0.0.2:7447",
        "tcp/10.0.0.3:7447",
    ]
    assert json.loads(conf.get_json("transport/link/tx/lease")) == 250
    assert json.loads(conf.get_json("transport/link/tx/keep_alive")) == 5


def test_config_file_is_the_base_and_options_override(tmp_path):
    f = tmp_path / "lab.json5"
    f.write_text(
        '{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7999"] },'
        " scouting: { multicast: { enabled: false } } }"
    )
    conf = bus.BusConfig(config_file=str(f), lease_ms=300).zenoh_config()
    assert json.loads(conf.get_json("mode")) == "client"
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7999"]
    assert json.loads(conf.get_json("transport/link/tx/lease")) == 300


def test_bad_config_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="not found"):
        bus.BusConfig(config_file=str(tmp_path / "missing.json5")).zenoh_config()
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: ")
    with pytest.raises(UserError, match=r"bad\.json5"):
        bus.BusConfig(config_file=str(bad)).zenoh_config()
    with pytest.raises(ParameterError, match="run"):
        bus.BusConfig(run="a/b")
    with pytest.raises(ParameterError, match="endpoint"):
        bus.BusConfig(listen=("127.0.0.1:7447",))
    with pytest.raises(ParameterError, match="lease_ms"):
        bus.BusConfig(lease_ms=0)


def test_keys_are_under_the_run_prefix():
    k = bus.keys("r7")
    assert k.powertrain == "flightdeck/r7/host/powertrain"
    assert k.aircraft == "flightdeck/r7/host/aircraft"
    assert k.events == "flightdeck/r7/host/events"
    assert k.intent == "flightdeck/r7/lever/intent"
    assert k.scene == "flightdeck/r7/lever/scene"
    assert k.state == "flightdeck/r7/lever/state"
    assert k.info == "flightdeck/r7/lever/info"
    assert k.cmd("fail") == "flightdeck/r7/cmd/fail"
    assert k.alive("device") == "flightdeck/r7/alive/device"


@pytest.mark.bus
def test_publisher_fills_seq_and_time_and_reader_gets_latest(pair):
    A, B = pair
    latest = A.latest(A.keys.state, LeverState)
    fifo = A.queue(A.keys.state, LeverState, 64)
    seen = []
    A.on_message(A.keys.state, LeverState, lambda m, k: seen.append((k, m.seq)))
    assert subscriptions_reached(A, B)
    pub = B.publisher(B.keys.state, LeverState, reliable=True)
    for i in range(10):
        sent = pub.put(state(0.01 * i), t_s=i / 100)
        assert sent.seq == i and sent.t_s == i / 100
    assert wait_for(lambda: len(seen) == 10)
    assert [s for _, s in seen] == list(range(10))
    assert {k for k, _ in seen} == {A.keys.state}
    got = [fifo.get(10.0) for _ in range(10)]
    assert [m.position_m for m in got] == [0.01 * i for i in range(10)]
    # the latest-value reader is a subscriber of its own: wait until the tenth reached it too
    assert wait_for(lambda: latest.last is not None and latest.last.seq == 9)
    last = latest.latest()
    assert last is not None and last.seq == 9 and last.t_s == 0.09
    assert latest.latest() is None and latest.last.seq == 9
    assert pub.put(state(0.0)).t_s == 0.0  # t_s kept from the message when not given
    with pytest.raises(TypeError):
        pub.put(Event(kind="x"))


@pytest.mark.bus
def test_bad_payloads_are_counted_with_the_reason(pair, caplog):
    A, B = pair
    sub = A.queue(A.keys.state, LeverState, 64)
    pub = B.publisher(B.keys.state, LeverState, reliable=True)
    assert pub.wait_matching(10.0)
    bad = [b"", b"\xff\xfe", b"[]", b'{"schema": 2}', b'{"position_m": "x"}', b"{" * 5000]
    for p in bad:
        pub.put_raw(p)
    pub.put(state(0.05))
    got = sub.get(10.0)
    assert got is not None and got.position_m == 0.05
    assert wait_for(lambda: A.stats.get(A.keys.state).rejected == len(bad))
    ks = A.stats.get(A.keys.state)
    assert ks.received == len(bad) + 1
    snap = A.stats.snapshot()
    assert snap["rejected"] == len(bad)
    assert snap["keys"][A.keys.state]["last_reason"]
    assert any(
        "rejected a payload on flightdeck/t1/lever/state" in r.message for r in caplog.records
    )
    # the log is rate-limited: far fewer lines than rejections
    assert sum("rejected a payload" in r.message for r in caplog.records) < len(bad)


@pytest.mark.bus
def test_finish_readers_counts_what_a_callback_thread_still_holds(pair):
    """A key read on a callback thread of its own can still hold messages when the answer to
    one put behind them has come on another key (a fuzzed lever counted 982 of 1,000 bad
    payloads on cmd/speed at its stop: CI, 2026-12-24); `finish_readers` stops reading and
    waits until that thread has counted its queue, and says when it could not in time."""
    A, B = pair
    n = 50
    release = threading.Event()
    got: list[float] = []

    def held(msg: LeverState, key: str) -> None:
        release.wait(30.0)  # a stand-in for a slow callback: its thread holds the queue
        got.append(msg.position_m)

    A.on_message(A.keys.state, LeverState, held)
    probe = threading.Event()
    A.on_message(f"{A.keys.prefix}/probe", Event, lambda m, k: probe.set(), direct=True)
    pub = B.publisher(B.keys.state, LeverState, reliable=True)
    after = B.publisher(f"{B.keys.prefix}/probe", Event, reliable=True)
    assert pub.wait_matching(10.0) and after.wait_matching(10.0)
    try:
        for i in range(n):
            pub.put(state(i * 1e-3))
        after.put(Event(kind="probe"))  # behind the n on the same link
        assert probe.wait(30.0)
        assert A.stats.get(A.keys.state).received < n  # arrived, not yet counted
        assert not A.finish_readers(0.2)  # the callback thread is still held
    finally:
        release.set()  # Zenoh's callback threads are not daemons: a held one would hang exit
    assert A.finish_readers(30.0)
    assert A.stats.get(A.keys.state).received == n and len(got) == n
    assert got == sorted(got)  # in order, none twice


@pytest.mark.bus
def test_nested_messages_round_trip(pair):
    A, B = pair
    sub = A.queue(A.keys.step, LeverStep, 4)
    pub = B.publisher(B.keys.step, LeverStep, reliable=True)
    assert pub.wait_matching(10.0)
    pt = PowertrainState(
        powerd_W=1.5e4, powera_W=2e5, power_shaft_W=1.5e4, ice_power_W=0.1, generator_power_W=0.2,
        battery_power_W=-3.0, motor_power_W=1.6e4, ice_available_W=1.9e5, soc_norm=0.7,
        bat_stat="normal", charging=False, regenerating=False, flow_case="a", fuel_kg=40.0,
        battery_temp_K=300.0, failures=("ice",),
    )  # fmt: skip
    req = pub.put(LeverStep(step=3, powertrain=pt, cues_on=False), t_s=0.03)
    assert sub.get(10.0) == req


@pytest.mark.bus
def test_liveliness_token_and_watch(pair):
    A, B = pair
    changes = []
    w = A.watch("lever", on_change=lambda k, up: changes.append((k, up)))
    assert not w.alive()
    B.token("lever")
    assert w.wait_alive(30.0)
    assert w.alive(A.keys.alive("lever"))
    B.close()  # the token leaves with the session
    assert w.wait_lost(30.0)
    assert changes == [(A.keys.alive("lever"), True), (A.keys.alive("lever"), False)]
    assert w.lost_count == 1


@pytest.mark.bus
def test_queryable_answers_info(pair):
    A, B = pair
    info = DeviceInfo(
        device_id="sim-1", kind="sim", stroke_m=0.15, force_limit_N=30.0, force_peak_N=60.0,
        state_rate_Hz=100.0, control_rate_Hz=10_000.0,
    )  # fmt: skip
    B.queryable(B.keys.info, lambda: info)
    # asked again until the queryable's declaration has reached A (a query before gets nothing)
    answers: list[list[DeviceInfo]] = []
    assert wait_for(lambda: answers.append(A.query(A.keys.info, DeviceInfo, 0.5)) or answers[-1])
    assert answers[-1] == [info]
    assert all(a in ([], [info]) for a in answers)


@pytest.mark.bus
def test_router_mode_routes_between_clients():
    port = free_port()
    ep = (f"tcp/127.0.0.1:{port}",)
    with (
        bus.open_bus(bus.BusConfig(run="r", mode="router", listen=ep)),
        bus.open_bus(bus.BusConfig(run="r", mode="client", connect=ep)) as c1,
        bus.open_bus(bus.BusConfig(run="r", mode="client", connect=ep)) as c2,
    ):
        sub = c1.queue(c1.keys.events, Event, 4)
        pub = c2.publisher(c2.keys.events, Event, reliable=True)
        assert pub.wait_matching(10.0)
        pub.put(Event(kind="lever_lost"))
        got = sub.get(10.0)
        assert got is not None and got.kind == "lever_lost"


def test_a_config_file_that_opens_every_interface_is_warned_about(tmp_path, caplog):
    f = tmp_path / "open.json5"
    f.write_text('{ mode: "peer" }')
    bus.BusConfig(config_file=str(f)).zenoh_config()
    text = " ".join(r.message for r in caplog.records)
    assert "every interface" in text and "multicast scouting is on" in text
    caplog.clear()
    ok = tmp_path / "closed.json5"
    ok.write_text(
        '{ listen: { endpoints: ["tcp/127.0.0.1:7447"] }, scouting: { multicast: { enabled: false } } }'
    )
    bus.BusConfig(config_file=str(ok)).zenoh_config()
    assert not caplog.records


@pytest.mark.bus
def test_matching_status_and_observer_only_streams(pair):
    A, B = pair
    pub = B.publisher(B.keys.aircraft, Event, observers_only=True)
    assert not pub.matching
    for _ in range(3):
        pub.put(Event(kind="x"))
    assert pub.skipped == 3 and pub.seq == 3  # not sent: nobody listens
    sub = A.queue(A.keys.aircraft, Event, 8)
    assert pub.wait_matching(30.0) and wait_for(lambda: pub._matched, 30.0)
    pub.put(Event(kind="y"))
    got = sub.get(10.0)
    assert got is not None and got.kind == "y" and got.seq == 3
    sub.undeclare()
    assert wait_for(lambda: not pub.matching, 30.0)


@pytest.mark.parametrize("start", ["inherited", "idle"])
def test_priority_is_raised_demoted_when_saturated_and_restored(start):
    """A loop's thread in SCHED_RR goes back, when its loop saturates and when it is
    restored, to the non-real-time class it started in: SCHED_OTHER, or SCHED_IDLE where its
    starter asked for idle CPU only (`chrt -i 0`), not SCHED_OTHER."""
    import os
    import threading

    from cosim.bus.pacing import Pacer, raise_priority, restore_priority

    out = {}

    def body():
        if start == "idle":
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        out["policy0"] = os.sched_getscheduler(0)
        nice0 = os.nice(0)
        out["granted"] = raise_priority(realtime=True)
        out["policy_rr"] = os.sched_getscheduler(0)
        pace = Pacer(0.002)
        for _ in range(200):  # a loop busy 1.5 ms of every 2 ms: saturated
            t = time.perf_counter()
            while time.perf_counter() - t < 0.0015:
                pass
            pace.wait()
            if pace.demoted:  # back in its class: SCHED_IDLE gets no CPU beside a busy one
                break
        out["demoted"], out["policy_after"] = pace.demoted, os.sched_getscheduler(0)
        restore_priority()
        out["restored"] = (os.sched_getscheduler(0), os.nice(0) == nice0)

    th = threading.Thread(target=body)
    th.start()
    th.join(START_S)  # a hang guard: in SCHED_IDLE beside a flake hunt's hogs, CPU comes late
    assert not th.is_alive(), "the loop's thread did not end"
    if out["granted"] != "rr":
        pytest.skip(f"SCHED_RR not allowed here ({out['granted'] or 'nothing'} granted)")
    ordinary = out["policy0"]  # SCHED_OTHER, or SCHED_IDLE (asked for, or a caller's class)
    assert ordinary in (os.SCHED_OTHER, os.SCHED_IDLE)
    if start == "idle":
        assert ordinary == os.SCHED_IDLE
    assert out["policy_rr"] == os.SCHED_RR
    assert out["demoted"] and out["policy_after"] == ordinary
    assert out["restored"] == (ordinary, True)


def test_a_demoted_loop_is_promoted_again_and_a_wait_is_not_busy():
    """`busy_norm` is the loop's own CPU time a period: a body that sleeps 75 % of each period
    (preempted, or waiting for the GIL, is the same: no CPU) stays in SCHED_RR; a body that
    computes 75 % is demoted, and once it computes 5 % it is back in SCHED_RR."""
    import os
    import threading

    from cosim.bus.pacing import Pacer, raise_priority, restore_priority

    out: dict = {}

    def spin(s: float) -> None:
        t = time.perf_counter()
        while time.perf_counter() - t < s:
            pass

    def body():
        out["policy0"] = os.sched_getscheduler(0)  # the ordinary class it goes back to
        out["granted"] = raise_priority(realtime=True)
        try:
            loops()
        finally:
            restore_priority()

    def loops():
        pace = Pacer(0.002)
        for _ in range(150):  # waiting 1.5 ms of every 2 ms: not busy
            time.sleep(0.0015)  # the pacing loop's body: waiting, not busy
            pace.wait()
        out["waiting"] = (pace.demotions, pace.busy_norm, os.sched_getscheduler(0))
        for _ in range(400):  # computing 1.5 ms of every 2 ms: saturated
            spin(0.0015)
            pace.wait()
            if pace.demotions:
                break
        out["saturated"] = (pace.demotions, os.sched_getscheduler(0))
        for _ in range(400):  # computing 0.1 ms of every 2 ms: light again
            spin(0.0001)
            pace.wait()
            if os.sched_getscheduler(0) == os.SCHED_RR:
                break
        # (unrounded: the loop stops at the first step under the threshold, 0.2496 say)
        out["light"] = (pace.demotions, pace.busy_norm, os.sched_getscheduler(0))
        pace2 = Pacer(0.002)  # a new flight's Pacer on the same thread, demoted meanwhile
        for _ in range(400):
            spin(0.0015)
            pace.wait()
            if pace.demotions == 2:
                break
        for _ in range(5):
            spin(0.0001)
            pace2.wait()
        out["next_pacer"] = (pace.demotions, os.sched_getscheduler(0))

    th = threading.Thread(target=body)
    th.start()
    th.join(START_S)  # a hang guard
    assert not th.is_alive(), "the loop's thread did not end"
    if out["granted"] != "rr":
        pytest.skip(f"SCHED_RR not allowed here ({out['granted'] or 'nothing'} granted)")
    demotions, busy, policy = out["waiting"]
    assert demotions == 0 and busy < 0.25 and policy == os.SCHED_RR, out
    assert out["saturated"] == (1, out["policy0"]), out
    demotions, busy, policy = out["light"]
    assert demotions == 1 and busy < 0.25 and policy == os.SCHED_RR, out
    assert out["next_pacer"] == (2, os.SCHED_RR), out


@pytest.mark.bus
@pytest.mark.parallel  # judges no timing
def test_a_realtime_loop_moves_zenohs_threads_and_never_the_programs():
    """An open session has threads named as Zenoh's runtime names them (a Zenoh release that
    renamed them would leave them out of the real-time class: this fails then). A loop's
    PriorityLease moves them below it; a Python thread of the program keeps its class (in
    SCHED_RR, every process it started would inherit it)."""
    import os

    from cosim.bus.pacing import RR_OTHERS_PRIORITY, PriorityLease, zenoh_threads

    done = threading.Event()
    bystander = threading.Thread(target=done.wait, daemon=True)
    bystander.start()
    mine = os.sched_getscheduler(0)  # SCHED_OTHER, or whatever class pytest was started in
    out: dict = {}
    with bus.open_bus(bus.BusConfig(listen=(f"tcp/127.0.0.1:{free_port()}",))):
        # a new thread takes its name once it first runs (a loaded machine: not yet, in CI)
        deadline = time.monotonic() + 30.0
        while not (zt := zenoh_threads()):
            assert time.monotonic() < deadline, "no thread named as Zenoh's runtime names them"
            time.sleep(0.05)  # polling interval: until the runtime's threads have run

        def loop() -> None:
            lease = PriorityLease()
            lease.renew()
            out["granted"] = lease.granted
            out["zenoh"] = {os.sched_getparam(t).sched_priority for t in zt}
            out["bystander"] = os.sched_getscheduler(bystander.native_id)
            lease.close()

        th = threading.Thread(target=loop)
        th.start()
        th.join(30)
    done.set()
    if out["granted"] != "rr":
        pytest.skip(f"SCHED_RR not allowed here ({out['granted'] or 'nothing'} granted)")
    assert out["zenoh"] == {RR_OTHERS_PRIORITY}
    assert out["bystander"] == mine  # a thread inherits its starter's class
    assert os.sched_getscheduler(0) == mine  # this (pytest's) thread too


def test_config_file_from_the_environment(tmp_path, monkeypatch):
    f = tmp_path / "env.json5"
    f.write_text(
        '{ connect: { endpoints: ["tcp/127.0.0.1:7998"] }, listen: { endpoints: ["tcp/127.0.0.1:0"] },'
        " scouting: { multicast: { enabled: false } } }"
    )
    monkeypatch.setenv(bus.CONFIG_ENV, str(f))
    conf = bus.BusConfig(listen=("tcp/127.0.0.1:7001",)).zenoh_config()
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7998"]
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7001"]
    monkeypatch.setenv(bus.CONFIG_ENV, str(tmp_path / "nope.json5"))
    with pytest.raises(UserError, match="not found"):
        bus.BusConfig().zenoh_config()


@pytest.mark.bus
def test_poll_reader_decodes_on_the_callers_thread_and_counts_every_sample(pair):
    A, B = pair
    sub = A.poller(A.keys.state, LeverState, 64)
    other = A.latest(A.keys.state, LeverState)
    assert not hasattr(other, "poll")  # one reader class a way of reading
    other.undeclare()  # (it would count every sample a second time)
    assert sub.poll() is None  # nothing yet: None at once
    pub = B.publisher(B.keys.state, LeverState, reliable=True)
    assert pub.wait_matching(10.0)
    for i in range(5):
        pub.put(state(0.01 * i))
        pub.put_raw(b'{"position_m": "x"}')
    got: list[LeverState] = []

    def five() -> bool:
        m = sub.poll()
        if m is not None:
            got.append(m)
        return len(got) == 5

    assert wait_for(five)
    assert [m.position_m for m in got] == [0.01 * i for i in range(5)]
    assert sub.last == got[-1]
    # the invalid ones are counted when they are polled, each of them
    assert wait_for(lambda: sub.poll() is None and A.stats.get(A.keys.state).rejected == 5), (
        A.stats.snapshot()
    )
    assert A.stats.get(A.keys.state).received == 10
    sub.undeclare()
    assert sub.poll() is None  # undeclared: nothing, no exception


@pytest.mark.bus
def test_poll_readers_latest_reads_at_most_its_cap_a_call(pair):
    """A paced loop's read is capped (`cosim.bus.READ_MAX`): ten waiting, a cap of four
    reads the 4th, then the 8th, then the 10th, then nothing; each counted once."""
    A, B = pair
    sub = A.poller(A.keys.state, LeverState, 64)
    witness = A.queue(A.keys.state, LeverState, 16)  # the same session's other subscriber
    pub = B.publisher(B.keys.state, LeverState, reliable=True)
    assert pub.wait_matching(10.0)
    for i in range(10):
        pub.put(state(0.01 * i))
    for _ in range(10):  # all ten have reached session A (and so sub's FIFO)
        assert witness.get(10.0) is not None
    witness.undeclare()
    got = [sub.latest(4), sub.latest(4), sub.latest(4), sub.latest(4)]
    assert [None if m is None else round(m.position_m, 2) for m in got] == [0.03, 0.07, 0.09, None]
    assert sub.last is not None and sub.last.position_m == pytest.approx(0.09)
    assert A.stats.get(A.keys.state).received == 20  # ten each, the witness's included
    sub.undeclare()


@pytest.mark.bus
def test_remote_only_leaves_out_the_sessions_own_messages(pair):
    A, B = pair
    own = A.queue(A.keys.intent, LeverState, 8, remote_only=True)
    every = A.queue(A.keys.intent, LeverState, 8)
    assert subscriptions_reached(A, B)
    A.publisher(A.keys.intent, LeverState, reliable=True).put(state(0.01))
    B.publisher(B.keys.intent, LeverState, reliable=True).put(state(0.02))
    assert {every.get(10.0).position_m, every.get(10.0).position_m} == {0.01, 0.02}
    assert own.get(10.0).position_m == 0.02 and own.get(0.3) is None
    # a remote-only observer stream is not sent while only this session listens
    pub = A.publisher(A.keys.intent, LeverState, observers_only=True, remote_only=True)
    pub.put(state(0.03))
    assert pub.skipped == 1 and every.get(0.3) is None


def test_the_generated_finite_check_agrees_with_a_walk_of_every_field():
    """messages.decode rejects a non-finite number anywhere in a message; its per-type check
    is generated code, compared here with a plain recursive walk on messages with one float
    (nested ones included) made NaN, inf or -inf in turn."""
    import math
    import random

    import msgspec

    from cosim.contracts import messages

    def walk(o) -> bool:
        if isinstance(o, float):
            return math.isfinite(o)
        if isinstance(o, msgspec.Struct):
            return all(walk(getattr(o, f)) for f in o.__struct_fields__)
        if isinstance(o, tuple):
            return all(walk(x) for x in o)
        return True

    def spoil(o, rng):
        """`o` with one float somewhere in it replaced by a non-finite value."""
        floats = [f for f in o.__struct_fields__ if isinstance(getattr(o, f), float)]
        nested = [
            f for f in o.__struct_fields__
            if isinstance(getattr(o, f), msgspec.Struct)
            or (isinstance(getattr(o, f), tuple) and getattr(o, f)
                and isinstance(getattr(o, f)[0], msgspec.Struct))
        ]  # fmt: skip
        if nested and (not floats or rng.random() < 0.5):
            f = rng.choice(nested)
            v = getattr(o, f)
            if isinstance(v, tuple):
                i = rng.randrange(len(v))
                return msgspec.structs.replace(o, **{f: (*v[:i], spoil(v[i], rng), *v[i + 1 :])})
            return msgspec.structs.replace(o, **{f: spoil(v, rng)})
        bad = rng.choice([math.nan, math.inf, -math.inf])
        return msgspec.structs.replace(o, **{rng.choice(floats): bad})

    pt = PowertrainState(
        powerd_W=1.5e4, powera_W=2e5, power_shaft_W=1.5e4, ice_power_W=0.1, generator_power_W=0.2,
        battery_power_W=-3.0, motor_power_W=1.6e4, ice_available_W=1.9e5, soc_norm=0.7,
        bat_stat="normal", charging=False, regenerating=False, flow_case="a", fuel_kg=40.0,
        battery_temp_K=300.0,
    )  # fmt: skip
    scene = messages.HapticScene(
        friction=messages.Friction(),
        bumps=(messages.Bump(), messages.Bump(center_m=0.1)),
        graininess=messages.Graininess(),
        return_force=messages.ReturnForce(),
    )
    samples = [
        pt,
        LeverStep(step=1, powertrain=pt, intent=messages.LeverIntent(position_m=0.02)),
        messages.LeverReply(step=1, scene=scene, state=state(0.05)),
        scene,
        state(0.05),
    ]
    rng = random.Random(5)
    for good in samples:
        check = messages._checker(type(good))
        assert check(good) and walk(good)
        for _ in range(200):
            bad = spoil(good, rng)
            assert not walk(bad)
            assert not check(bad), bad
    # absent optional parts are fine
    assert messages._checker(LeverStep)(LeverStep(step=1, powertrain=pt, intent=None))
    assert messages._checker(messages.HapticScene)(messages.HapticScene())


@pytest.mark.bus
def test_a_direct_callback_runs_on_zenohs_own_thread_without_a_hand_off(pair):
    """zenoh-python's default runs a Python callback in a Python thread it started (a
    threading.Thread fed by the network thread); `direct=True` runs it on the network thread
    itself, which Python's threading module does not know (a dummy thread object)."""
    A, B = pair
    seen: dict[str, list] = {"default": [], "direct": []}

    def on(kind: str):
        return lambda m, k: seen[kind].append((m.seq, threading.current_thread()))

    A.on_message(A.keys.state, LeverState, on("default"))
    A.on_message(A.keys.state, LeverState, on("direct"), direct=True)
    assert subscriptions_reached(A, B)
    pub = B.publisher(B.keys.state, LeverState, reliable=True)
    for i in range(5):
        pub.put(state(0.01 * i))
    assert wait_for(lambda: len(seen["default"]) == 5 and len(seen["direct"]) == 5)
    assert [s for s, _ in seen["direct"]] == list(range(5))  # in order, every one
    assert not any(isinstance(t, threading._DummyThread) for _, t in seen["default"])
    assert all(isinstance(t, threading._DummyThread) for _, t in seen["direct"])
    assert A.stats.get(A.keys.state).received == 10  # both readers count what they decode
