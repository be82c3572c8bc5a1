"""lever.node: lockstep answers (cache, new-run reset), real-time cue logic for an external
device, fading on host loss, and `cosim lever`'s bad-input exits."""

from __future__ import annotations

import threading
import time

import pytest

from cosim.bus import BusConfig, open_bus
from cosim.bus.pacing import Pacer, PriorityLease
from cosim.contracts.errors import ParameterError, UserError
from cosim.contracts.messages import HapticScene, LeverReply, LeverState, LeverStep
from cosim.contracts.spec import LeverControllerSpec
from lever.controller import build
from lever.node import LeverNode, NodeParams
from tests.conftest import free_port
from tests.cosim.busutil import LEVER_UP_S, intent, powertrain, wait_for


def test_params_are_checked():
    with pytest.raises(UserError, match="real time only"):
        NodeParams(mode="lockstep", device="external")
    with pytest.raises(ParameterError, match="speed"):
        NodeParams(speed=0.0)
    with pytest.raises(ParameterError, match="exchange_ticks"):
        NodeParams(spec=LeverControllerSpec(exchange_ticks=0))
    with pytest.raises(ParameterError, match="position0_m"):
        NodeParams(spec=LeverControllerSpec(position0_m=-0.01))


@pytest.mark.parametrize(
    ("args", "what"),
    [
        (["--mode", "lockstep", "--device", "external"], "real time only"),
        # checked once the lever's session is open (the hand set is the controller spec's)
        pytest.param(["--hand", "zz"], "unknown hand", marks=pytest.mark.bus),
        (["--listen", "127.0.0.1:80"], "endpoint"),
        (["--duration", "-1"], "--duration"),
    ],
)
def test_cosim_lever_bad_input_exits_2_without_traceback(args, what, capsys):
    """In process (cosim.cli.main, what `cosim` runs): a process started only to be refused
    took over 60 s to start on the loaded machine (scripts/flake-hunt, 2 of 20)."""
    from cosim.cli import main

    assert main(["lever", "--connect", "tcp/127.0.0.1:9", *args]) == 2
    err = capsys.readouterr().err
    assert what in err and "Traceback" not in err


class _Running:
    """A LeverNode running in a thread on its own session; stopped on exit."""

    def __init__(self, ep: str, params: NodeParams) -> None:
        self.bus = open_bus(BusConfig(run="nd", connect=(ep,)))
        self.node = LeverNode(self.bus, params)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.node.run, args=(self.stop,), daemon=True)

    def __enter__(self) -> LeverNode:
        self.thread.start()
        return self.node

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(10)
        self.bus.close()


@pytest.fixture
def host():
    ep = f"tcp/127.0.0.1:{free_port()}"
    with open_bus(BusConfig(run="nd", listen=(ep,))) as bus:
        yield ep, bus


def _req(k: int) -> LeverStep:
    t = k / 100
    return LeverStep(t_s=t, step=k, powertrain=powertrain(t), intent=intent(t))


@pytest.mark.bus
def test_lockstep_repeats_from_cache_and_restarts_on_a_new_run(host):
    ep, bus = host
    replies = bus.queue(bus.keys.reply, LeverReply, 64)
    bus.token("host")
    with _Running(ep, NodeParams(mode="lockstep")) as node:
        assert bus.watch("lever").wait_alive(LEVER_UP_S)
        pub = bus.publisher(bus.keys.step, LeverStep, reliable=True)
        assert pub.wait_matching(30.0)
        ref = build(LeverControllerSpec())
        want = {
            k: ref.exchange(k, k / 100, _req(k).powertrain, _req(k).intent, True)[1]
            for k in (0, 1, 2)
        }
        for k in (0, 1, 1, 2):  # step 1 asked twice: answered twice (from the cache), run once
            pub.put(_req(k))
            got = replies.get(30.0)
            assert got is not None and got.step == k and got.state == want[k]
        assert wait_for(lambda: node.steps == 3, 30.0) and node.resets == 0
        pub.put(_req(0))  # a new run: the lever starts again from its initial state
        got = replies.get(30.0)
        fresh = build(LeverControllerSpec())
        assert got.state == fresh.exchange(0, 0.0, _req(0).powertrain, _req(0).intent, True)[1]
        assert node.resets == 1


@pytest.mark.bus
def test_lockstep_lever_fades_when_the_host_is_gone(host):
    ep, bus = host
    states = []
    bus.on_message(bus.keys.state, LeverState, lambda m, k: states.append(m))
    host2 = open_bus(BusConfig(run="nd", connect=(ep,)))
    host2.token("host")
    with _Running(ep, NodeParams(mode="lockstep")) as node:
        assert bus.watch("lever").wait_alive(LEVER_UP_S)
        pub = host2.publisher(host2.keys.step, LeverStep, reliable=True)
        assert pub.wait_matching(30.0)
        for k in range(5):
            pub.put(_req(k))
        assert wait_for(lambda: node.steps == 5, 30.0)
        assert node.free_steps == 0  # the device never runs on its own while the host is there
        host2.close()
        assert wait_for(lambda: node.free_steps >= 10, 30.0)
        assert node.host_lost_count == 1
        # the free states as this session receives them (the node's count is the sender's:
        # what it published may still be on the way)
        assert wait_for(lambda: sum(s.step == -1 for s in states) >= 10, 30.0)
        free = [s for s in states if s.step == -1]
        assert free[-1].t_s > _req(4).t_s  # the lever's clock runs on past the last request


@pytest.mark.bus
def test_a_host_lost_before_its_first_request_then_back_starts_from_the_initial_state(host):
    """A lever that free-ran (a host seen, then lost before asking anything: a starved host
    whose lease ran out) answers the next step 0 as in-process, not from its drifted device
    (flake hunt: a lockstep run's step 0 differed by the sensor's noise)."""
    ep, bus = host
    replies = bus.queue(bus.keys.reply, LeverReply, 64)
    host2 = open_bus(BusConfig(run="nd", connect=(ep,)))
    host2.token("host")
    with _Running(ep, NodeParams(mode="lockstep")) as node:
        assert bus.watch("lever").wait_alive(LEVER_UP_S)
        assert wait_for(lambda: node.host_seen, 30.0)
        host2.close()  # the run's host goes before its first request (this session has no token)
        assert wait_for(lambda: node.free_steps >= 10, 30.0)  # the device ran on its own
        bus.token("host")
        pub = bus.publisher(bus.keys.step, LeverStep, reliable=True)
        assert pub.wait_matching(30.0)
        pub.put(_req(0))
        got = replies.get(30.0)
        fresh = build(LeverControllerSpec())
        assert got is not None and got.step == 0
        assert got.state == fresh.exchange(0, 0.0, _req(0).powertrain, _req(0).intent, True)[1]
        assert node.resets == 1


@pytest.mark.bus
def test_realtime_cue_logic_drives_an_external_device(host):
    """--device external: scenes computed from the host's newest request and the device's
    reported position, labelled with the request's time; one neutral scene when the host goes."""
    ep, bus = host
    scenes: list[HapticScene] = []
    bus.on_message(bus.keys.scene, HapticScene, lambda m, k: scenes.append(m))
    dev_pub = bus.publisher(bus.keys.state, LeverState)
    host2 = open_bus(BusConfig(run="nd", connect=(ep,)))
    host2.token("host")
    with _Running(ep, NodeParams(mode="realtime", device="external")) as node:
        assert bus.watch("lever").wait_alive(LEVER_UP_S)
        req = host2.publisher(host2.keys.step, LeverStep)
        pace = Pacer(0.01)
        lease = PriorityLease()  # this loop is the real-time host: its exchange's class
        try:
            for k in range(100):
                lease.renew()
                t = k / 100
                # a device pushed past the wall of a low powera: the cue logic sends a return force
                dev_pub.put(
                    LeverState(
                        t_s=t,
                        position_m=0.1,
                        velocity_m_s=0.0,
                        force_meas_N=0.0,
                        force_ref_N=0.0,
                        motor_force_N=0.0,
                    )
                )
                req.put(LeverStep(t_s=t, step=k, powertrain=powertrain(t, powera_W=40e3)))
                pace.wait()
        finally:
            lease.close()
        assert wait_for(lambda: node.steps > 50, 30.0)
        # received here, not only sent by the node
        assert wait_for(lambda: any(s.return_force is not None for s in scenes), 30.0)
        cued = [s for s in scenes if s.return_force is not None]
        assert {s.t_s for s in cued} <= {k / 100 for k in range(100)}
        host2.close()  # the host is gone: the neutral scene once, then nothing
        assert wait_for(lambda: node.free_steps > 5, 30.0)
        # the neutral scene has arrived here (the node sent it at its first free step)
        assert wait_for(lambda: bool(scenes) and scenes[-1].return_force is None, 30.0)
        n_after = len(scenes)
        time.sleep(0.2)  # a quiet window: nothing more may come (an absence, not a wait)
        assert len(scenes) == n_after and node.host_lost_count == 1
        last = scenes[-1]
        assert last.friction is None and last.bumps == () and last.return_force is None
        assert scenes[-2].return_force is not None  # exactly one neutral scene


def test_speed_clock_is_continuous_across_a_change():
    """On an injected wall clock: simulated time is wall time x speed, re-anchored at a change
    (no jump), and a later change keeps what was accumulated."""
    from lever.node import SpeedClock

    wall = [100.0]
    clock = SpeedClock(2.0, wall=lambda: wall[0])
    assert clock() == 0.0
    wall[0] += 0.05
    before = clock()
    assert before == pytest.approx(0.1, rel=1e-12)
    clock.set_speed(10.0)
    assert clock() == before  # no jump at the change
    wall[0] += 0.05
    assert clock() == pytest.approx(before + 0.5, rel=1e-12)
    assert clock.speed == 10.0
    clock.set_speed(0.5)
    wall[0] += 2.0
    assert clock() == pytest.approx(before + 0.5 + 1.0, rel=1e-12)
    # the product `wall x speed` it replaces would have jumped by 100 s x (0.5 - 10)
    assert abs(clock() - wall[0] * 0.5) > 10.0


class _Host(threading.Thread):
    """A host's request stream at the exchange rate (100 Hz of simulated time) at a speed
    factor; `paused` set: no requests (the host's run clock stands still). Its loop holds the
    real-time host's priority lease (cosim.host.links.RealtimeLink): at nice 0 in pytest's
    process, a neighbour could delay a request past the node's 50 ms host timeout."""

    def __init__(self, bus, speed: float = 1.0) -> None:
        super().__init__(daemon=True)
        self.pub = bus.publisher(bus.keys.step, LeverStep)
        self.speed = speed
        self.paused = threading.Event()
        self.stop = threading.Event()
        self.k = 0
        self.sent: list[tuple[float, float]] = []  # (wall, t_s)

    def run(self) -> None:
        pace = Pacer(0.01 / self.speed)
        lease = PriorityLease()
        try:
            self._loop(pace, lease)
        finally:
            lease.close()

    def _loop(self, pace: Pacer, lease: PriorityLease) -> None:
        while not self.stop.is_set():
            lease.renew()  # held during a pause too: the host's loop runs on, idle
            pace.wait()
            if self.paused.is_set():
                pace.reset()
                continue
            # logged before it is put: a state that answers it never arrives before its log
            self.sent.append((time.monotonic(), self.k / 100))
            self.pub.put(_req(self.k))
            self.k += 1


@pytest.mark.bus
def test_realtime_lever_follows_the_hosts_speed_factor(host):
    """cmd/speed (the web view's speed choice, which the host obeys) paces the lever node as
    well: its loop period and its device, which follows the host's requests (here four times
    as fast as the wall clock); a value the host would refuse is counted."""
    from cosim.contracts.messages import Command

    ep, bus = host
    bus.token("host")
    with _Running(ep, NodeParams(mode="realtime", device="sim")) as node:
        assert bus.watch("lever").wait_alive(LEVER_UP_S)
        assert wait_for(lambda: node.pacer is not None, 10.0)
        period1 = node.pacer.period_s
        cmd = bus.publisher(bus.keys.cmd("speed"), Command, reliable=True)
        assert cmd.wait_matching(10.0)
        cmd.put(Command(name="speed", value="4"))
        assert wait_for(lambda: node.speed == 4.0, 10.0)
        assert node.pacer.period_s == pytest.approx(period1 / 4)
        # the device follows the host's requests, here sent four times as fast as the wall
        # clock, and keeps stepping on them (the rate it reaches on the wall clock is a
        # real-time figure: `cosim bench`, not a test)
        assert node.clock.speed == 4.0
        h = _Host(bus, speed=4.0)
        h.start()
        try:
            assert wait_for(lambda: h.k > 20, 10.0)
            ticks0 = node.protocol_device.tick
            assert wait_for(lambda: node.protocol_device.tick >= ticks0 + 2_000, 30.0)
        finally:
            h.stop.set()
            h.join(5)
        for bad in ("fast", "0", "1e9"):
            cmd.put(Command(name="speed", value=bad))
        key = bus.keys.cmd("speed")
        assert wait_for(lambda: node.bus.stats.get(key).rejected == 3, 10.0)
        assert node.speed == 4.0 and node.speed_changes == 1


@pytest.mark.bus
def test_realtime_lever_holds_while_the_host_is_paused(host):
    """One clock: the simulated device's states carry the host's simulation time. The host
    pauses for 1.5 s (its token stays, its requests stop): the device's time stands still
    (states still published, fresh for the host's link, with one time), no neutral scene is
    sent; after the pause the device's time is never ahead of the host's requests by more than
    the node allows (15 ms), and runs on with them (without the hold it would be 1.5 s ahead,
    for good)."""
    ep, bus = host
    states: list[tuple[float, LeverState]] = []
    scenes: list[HapticScene] = []
    bus.on_message(
        bus.keys.state,
        LeverState,
        lambda m, k: states.append((time.monotonic(), m)),
    )
    bus.on_message(bus.keys.scene, HapticScene, lambda m, k: scenes.append(m))
    bus.token("host")
    with _Running(ep, NodeParams(mode="realtime", device="sim")) as node:
        assert bus.watch("lever").wait_alive(LEVER_UP_S)
        h = _Host(bus)
        h.start()
        try:
            assert wait_for(lambda: h.k > 100, 20.0)
            h.paused.set()
            t_pause = time.monotonic()
            n_before = len(scenes)
            time.sleep(1.5)  # the scenario: the host's pause lasts 1.5 s (not a wait)
            during = [s for w, s in states if t_pause + 0.2 < w]
            t_paused = h.k / 100
            n_scenes = len(scenes)
            h.paused.clear()
            t_resume = time.monotonic()
            assert wait_for(lambda: h.k > t_paused * 100 + 100, 20.0)
        finally:
            t_stop = time.monotonic()  # after this the node loses the host: its own clock
            h.stop.set()
            h.join(5)
        # held: published at >= 20 Hz, one time, at most 1.5 exchanges past the last request
        assert len(during) >= 20
        assert {s.t_s for s in during} == {during[0].t_s}
        assert t_paused - 0.01 <= during[0].t_s <= t_paused + 0.016  # + the half-exchange lead
        neutral = [
            s
            for s in scenes[n_before:n_scenes]
            if s.friction is None and not s.bumps and s.return_force is None
        ]
        assert scenes[n_before - 1].friction is not None and not neutral
        assert node.host_lost_count == 0 and node.held_steps > 0
        # after the pause: the device's time follows the host's requests, never ahead
        sent = [(w, t) for w, t in h.sent if w > t_resume + 0.3]
        after = [(w, s.t_s) for w, s in states if t_resume + 0.3 < w < t_stop]
        assert sent and after
        worst_ahead = 0.0
        for w, t_dev in after:
            # the host's newest request at that moment (logged before it was put)
            t_host = max((t for ws, t in sent if ws <= w), default=None)
            if t_host is not None:
                worst_ahead = max(worst_ahead, t_dev - t_host)
        # ahead by construction at most one exchange (10 ms) plus the half-exchange lead
        # (5 ms) past the newest request (lever/node.py, _device_step: the device steps only up
        # to req.t_s + min(age x speed + lead, exchange + lead)), + one 0.1 ms tick of rounding
        # (the bug: the device's clock ran on through the pause, +1.5 s here, for good)
        assert worst_ahead <= 0.010 + 0.005 + 1e-4, worst_ahead
        # behind it: not a bound (a state's transit on this loaded machine only adds to it),
        # but order and completeness: the stamps never go back, and they ran on through the
        # second of requests after the pause, not held at the pause's time
        t_devs = [t for _, t in after]
        assert t_devs == sorted(t_devs)
        assert t_devs[-1] > t_paused + 0.5, (t_paused, t_devs[-1])


@pytest.mark.bus
def test_the_second_controller_look_lasts_until_the_start_up_is_done_and_finds_a_held_token(
    host,
):
    """`cosim lever` looks for a second controller while it warms its kernel up (a thread of
    its own, cosim.commands.lever._Look): with no other controller the look goes on until
    the start-up is done, past its own second (here 0 s); a held alive/lever ends it with the
    one-line refusal, raised on the command's thread. Order and outcome, no duration."""
    from cosim.commands.lever import _Look, _refuse_a_second_controller

    ep, hbus = host
    hbus.token("host")
    with open_bus(BusConfig(run="nd", connect=(ep,))) as me:
        queries = []
        real_present = me.present

        def present(who: str, timeout_s: float = 1.0) -> bool:
            queries.append(ready.is_set())
            return real_present(who, timeout_s=timeout_s)

        me.present = present  # type: ignore[method-assign]
        ready = threading.Event()
        # the start-up ends once the look has asked 5 times (the old 0 s look asked once)
        threading.Thread(
            target=lambda: wait_for(lambda: len(queries) >= 5, 60.0) and ready.set(), daemon=True
        ).start()
        _refuse_a_second_controller(me, host_wait_s=30.0, look_s=0.0, ready=ready)
        assert ready.is_set() and len(queries) >= 5 and not all(queries)

        hbus.token("lever")  # another controller holds the run's token
        look = _Look(me)
        with pytest.raises(UserError, match="another lever controller is on run 'nd'"):
            look.result()

        # a start-up that failed abandons the look: its thread has ended before the session
        # closes (a daemon thread left in a query at exit aborted the process, CI of c29e9e5),
        # and what it found is dropped (the start-up's failure is the report)
        look = _Look(me)
        look.abandon()
        assert not look._thread.is_alive() and look.error is None
        look.result()  # raises nothing
        # the cancel itself: a look told to stop reports nothing, though the token is held
        cancel = threading.Event()
        cancel.set()
        _refuse_a_second_controller(me, host_wait_s=30.0, look_s=30.0, cancel=cancel)


@pytest.mark.bus
def test_the_look_asks_the_host_which_sees_every_controller_of_its_run(host):
    """The host answers host/lever_held from its own watch of alive/lever (every controller
    links to its host; a controller's own query reaches only the peers gossip has linked it
    to), and `cosim lever`'s look refuses on that answer alone: here the host says a lever is
    held while no session holds the token, and the look (0 s of its own) refuses."""
    from cosim.commands.lever import _refuse_a_second_controller
    from cosim.contracts.messages import LeverPresence
    from cosim.host.links import LockstepLink

    ep, hbus = host
    link = LockstepLink(hbus)  # the host's link: its token, its watch, its answer
    try:
        with open_bus(BusConfig(run="nd", connect=(ep,))) as me:
            assert wait_for(lambda: me.present("host", timeout_s=0.5), 30.0)
            answers = me.query(me.keys.lever_held, LeverPresence, timeout_s=5.0)
            assert answers == [LeverPresence(held=False)]
            _refuse_a_second_controller(me, host_wait_s=30.0, look_s=0.0)  # nothing held

            with open_bus(BusConfig(run="nd", connect=(ep,))) as other:
                other.token("lever")  # a controller linked to the host
                assert wait_for(link.watch.alive, 30.0)
                answers = me.query(me.keys.lever_held, LeverPresence, timeout_s=5.0)
                assert answers == [LeverPresence(held=True)]

        # the host's answer alone decides: a host that says "held" with no token anywhere
        fake = open_bus(BusConfig(run="nf", listen=(f"tcp/127.0.0.1:{free_port()}",)))
        with fake:
            fake.queryable(fake.keys.lever_held, lambda: LeverPresence(held=True))
            fake.token("host")
            ep2 = fake.cfg.listen[0]
            with open_bus(BusConfig(run="nf", connect=(ep2,))) as me:
                assert not me.present("lever", timeout_s=0.5)
                with pytest.raises(UserError, match="another lever controller is on run 'nf'"):
                    _refuse_a_second_controller(me, host_wait_s=30.0, look_s=0.0)
    finally:
        link.close()


@pytest.mark.bus
def test_a_host_token_that_comes_during_the_look_is_asked_then():
    """Under load a new session's link to its host took longer than the look's first wait for
    the host (1 s), and the second controller was not refused (issue 14's hunt): a host whose
    token appears while the look still lasts is asked then. Here the host (saying "held", no
    token anywhere) declares itself only once the look has begun polling the bus."""
    from cosim.commands.lever import _refuse_a_second_controller
    from cosim.contracts.messages import LeverPresence

    ep = f"tcp/127.0.0.1:{free_port()}"
    with open_bus(BusConfig(run="nl", listen=(ep,))) as fake:
        fake.queryable(fake.keys.lever_held, lambda: LeverPresence(held=True))
        with open_bus(BusConfig(run="nl", connect=(ep,))) as me:
            polls = []
            real_present = me.present

            def present(who: str, timeout_s: float = 1.0) -> bool:
                polls.append(who)
                return real_present(who, timeout_s=timeout_s)

            me.present = present  # type: ignore[method-assign]
            ready = threading.Event()  # the start-up: not done until the test says so
            found: list[BaseException] = []

            def look() -> None:
                try:
                    _refuse_a_second_controller(me, host_wait_s=0.0, look_s=0.0, ready=ready)
                except UserError as exc:
                    found.append(exc)

            t = threading.Thread(target=look, daemon=True)
            t.start()
            assert wait_for(lambda: len(polls) >= 2, 60.0)  # past its first wait, polling
            fake.token("host")  # the host's token comes now
            t.join(60.0)  # the look ends on the host's answer, with the start-up still going
            ready.set()
            t.join(60.0)
            assert not t.is_alive()
            assert found and "another lever controller is on run 'nl'" in str(found[0])
