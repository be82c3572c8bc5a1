"""Host and `cosim lever` as two processes on loopback: lockstep equals in-process; kill -9,
SIGSTOP and restart of the lever; real time with lag; the lever losing the host fades to neutral."""

from __future__ import annotations

import signal
import time

import psutil
import pytest

from cosim.bus import BusConfig, open_bus
from cosim.bus.pacing import Pacer
from cosim.contracts.messages import HapticScene, LeverState
from cosim.contracts.spec import LeverControllerSpec
from cosim.host.failsafe import Failsafe, FailsafeParams
from cosim.host.links import LockstepLink, RealtimeLink
from lever.controller import build
from lever.mapping import PowerLeverMap
from tests.conftest import free_port
from tests.cosim.busutil import (
    LEVER_UP_S,
    host_process,
    intent,
    lever_process,
    powertrain,
    wait_for,
)

pytestmark = pytest.mark.bus

LMAP = PowerLeverMap()


@pytest.fixture
def host():
    ep = f"tcp/127.0.0.1:{free_port()}"
    with open_bus(BusConfig(run="links", listen=(ep,), lease_ms=300)) as bus:
        yield ep, bus


@pytest.fixture
def host_default_lease():
    """A host session with Zenoh's own lease: `host`'s 300 ms one is for the tests of a lost
    lever; a test of something else must not lose the lever when this process is starved for
    300 ms (flake hunt under load: the lever dropped the host at step 274, or free-ran before
    step 0)."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    with open_bus(BusConfig(run="links", listen=(ep,))) as bus:
        yield ep, bus


@pytest.mark.parallel  # lockstep judges no timing (its reply timeout 10 s): docs/testing.md
def test_lockstep_over_the_bus_gives_the_in_process_results_bit_for_bit(host_default_lease):
    """Slow: a `cosim lever` process and 600 lockstep exchanges, each a round trip on the bus."""
    ep, bus = host_default_lease
    with lever_process(ep, "links", "--mode", "lockstep", "--hand", "b", "--seed", "7"):
        link = LockstepLink(bus, reply_timeout_s=10.0)  # a loaded shared machine stalls
        assert link.wait_for_lever(LEVER_UP_S)
        ref = build(LeverControllerSpec(hand="b", seed=7))
        for run in range(2):  # a second run (step 0 again) restarts the lever as in-process
            if run:
                ref = build(LeverControllerSpec(hand="b", seed=7))
            for k in range(300):
                t = k / 100
                pt, it = powertrain(t, powera_W=60e3 + 300e3 * (k < 150)), intent(t)
                got = link.exchange(k, t, pt, it, cues_on=k % 100 < 80)
                assert got is not None, f"run {run} step {k}: {link.stats()} {link.events}"
                want_scene, want_state = ref.exchange(k, t, pt, it, cues_on=k % 100 < 80)
                assert got == want_state, f"run {run} step {k}"
                assert link.last_scene == want_scene, f"run {run} step {k}"
        assert got.step == 299 and got.position_m > 0.03  # the lever did move
        assert any(e.kind == "lever_link_up" for e in link.pop_events())
        link.close()


def _fly(link, failsafe: Failsafe, k0: int, n: int, pace: Pacer | None = None):
    """n exchange steps of a host: the fail-safe decides the demand from the lever's state."""
    out = []
    for k in range(k0, k0 + n):
        t = k / 100
        st = link.exchange(k, t, powertrain(t), intent(t), True)
        healthy = st is not None and link.healthy
        demand = failsafe.update(t, healthy, LMAP.demand_W(st.position_m) if st else None)
        out.append((k, st, demand, failsafe.state))
        if pace is not None:
            pace.wait()
    return out


def test_lockstep_lever_kill9_sigstop_and_restart_while_the_host_runs(host):
    ep, bus = host
    link = LockstepLink(bus, reply_timeout_s=5.0)
    fs = Failsafe(FailsafeParams(hold_s=0.2, ramp_W_s=50e3, safe_flight_W=30e3, recover_W_s=1e6))
    with lever_process(ep, "links", "--mode", "lockstep") as lever:
        assert link.wait_for_lever(LEVER_UP_S)
        trace = _fly(link, fs, 0, 200)
        assert all(st is not None for _, st, _, _ in trace) and fs.state == "ok"
        held = trace[-1][2]
        lever.send_signal(signal.SIGKILL)
        lever.wait(5)
        # the host carries on: the next exchange answers None (token gone), never hangs
        assert wait_for(lambda: not link.watch.alive(), 30.0)
        t0 = time.monotonic()
        trace = _fly(link, fs, 200, 100)
        # not a speed figure: one exchange that waited for a reply would alone take the reply
        # timeout (5 s); 100 that do not wait take milliseconds
        assert time.monotonic() - t0 < link.reply_timeout_s
        assert all(st is None for _, st, _, _ in trace)
        assert trace[0][2] == held  # the last valid demand is held first
        assert fs.state == "safe" and fs.demand_W == 30e3  # then ramped to the safe value
    kinds = [e.kind for e in link.pop_events()]
    assert "lever_link_down" in kinds
    # a restarted lever controller is taken back without restarting the host
    with lever_process(ep, "links", "--mode", "lockstep") as lever:
        assert link.wait_for_lever(LEVER_UP_S)
        trace = _fly(link, fs, 300, 200)
        assert trace[-1][1] is not None and trace[-1][1].step == 499
        assert fs.state == "ok" and trace[-1][2] == LMAP.demand_W(trace[-1][1].position_m)
        # SIGSTOP: a hung lever is dropped when its lease runs out (300 ms here)
        lever.send_signal(signal.SIGSTOP)
        assert wait_for(lambda: psutil.Process(lever.pid).status() == psutil.STATUS_STOPPED)
        trace = _fly(link, fs, 500, 20)
        assert trace[0][1] is None  # the waiting exchange gave up when the lease ran out
        assert fs.state in ("hold", "ramp", "safe")
        lever.send_signal(signal.SIGCONT)  # it comes back: reconnects, is taken back
        assert wait_for(lambda: link.watch.alive(), 10.0)
        trace = _fly(link, fs, 520, 300)
        assert trace[-1][1] is not None and fs.state == "ok"
    kinds = [e.kind for e in fs.pop_events()]
    assert kinds.count("lever_lost") == 2 and kinds.count("lever_recovered") == 2
    link.close()


def test_a_realtime_link_that_does_not_exchange_still_reads_every_state_in_order(
    host_default_lease,
):
    """Before its first exchange (a prompt, the wait for the lever) nobody calls the link, yet
    its FIFOs are read (a full one would stop Zenoh's reading from that peer: a reliable sender
    then waits): 10,000 states, more than the FIFO holds, all counted; the newest is kept."""
    import threading

    ep, bus = host_default_lease
    link = RealtimeLink(bus, publish_powertrain=False)
    n = 10_000  # > the FIFO's 8,192
    dev = open_bus(BusConfig(run="links", connect=(ep,)))
    pub = dev.publisher(dev.keys.state, LeverState, reliable=True)
    assert pub.wait_matching(30.0)

    def send() -> None:
        zero = dict(velocity_m_s=0.0, force_meas_N=0.0, force_ref_N=0.0, motor_force_N=0.0)
        for i in range(n):
            pub.put(LeverState(seq=0, t_s=i * 0.005, position_m=0.01, **zero))  # seq: the put's

    sender = threading.Thread(target=send, daemon=True)  # daemon: a put that waits for good
    sender.start()
    counted = wait_for(lambda: bus.stats.get(bus.keys.state).received == n, 60.0)
    sender.join(5.0)
    assert counted and not sender.is_alive(), (bus.stats.get(bus.keys.state), sender.is_alive())
    dev.close()
    last = link._state.last
    assert last is not None and last.t_s == pytest.approx((n - 1) * 0.005)
    link.close()


def test_realtime_exchange_measures_lag_and_survives_a_lever_kill(host):
    ep, bus = host
    link = RealtimeLink(bus)
    fs = Failsafe()
    with lever_process(ep, "links", "--mode", "realtime") as lever:
        assert link.wait_for_lever(LEVER_UP_S)
        pace = Pacer(0.01)
        assert wait_for(lambda: link.exchange(0, 0.0, powertrain(0.0), intent(0.0)) is not None, 20)
        trace = _fly(link, fs, 0, 150, pace)
        fresh = [st for _, st, _, _ in trace if st is not None]
        assert len(fresh) > 100 and fresh[-1].position_m > fresh[0].position_m
        lag = link.lag_stats()
        assert lag and 0.0 <= lag["lag_p50_ms"] <= lag["lag_max_ms"]
        lever.send_signal(signal.SIGKILL)
        lever.wait(5)
        assert wait_for(lambda: not link.watch.alive(), 30.0)
        trace = _fly(link, fs, 150, 10, pace)
        assert all(st is None for _, st, _, _ in trace) and fs.active
    link.close()


def _observer(ep: str):
    return open_bus(BusConfig(run="links", connect=(ep,)))


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_a_lever_that_loses_the_host_fades_to_neutral(mode):
    """The host demands less than the lever's position: a return force pushes back. The host
    process is killed (-9); the patterns' force must be gone within 100 ms of the lever's own
    time."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    with (
        _observer_router(ep) as obs,
        lever_process(ep, "links", "--mode", mode),
        host_process(ep, "links", mode) as host,
    ):
        states: list[tuple[float, LeverState]] = []
        scenes: list[HapticScene] = []
        obs.on_message(
            obs.keys.state,
            LeverState,
            lambda m, k: states.append((time.monotonic(), m)),
        )
        obs.on_message(obs.keys.scene, HapticScene, lambda m, k: scenes.append(m))
        hosts = obs.watch("host")
        assert hosts.wait_alive(LEVER_UP_S)
        # the hand pushes past the wall of powera = 30 kW: a strong return force
        assert wait_for(lambda: bool(states) and states[-1][1].force_ref_N < -5.0, 2 * LEVER_UP_S)
        assert scenes[-1].return_force is not None
        host.send_signal(signal.SIGKILL)
        host.wait(10)
        t_lost = time.monotonic()
        assert hosts.wait_lost(10.0)
        assert wait_for(lambda: states[-1][0] > t_lost, 10.0)
        t_dev0 = next(s.t_s for w, s in states if w > t_lost)
        # the lever's own clock, not the wall's: a starved lever takes longer than 0.3 s of
        # wall time to run 0.3 s of its own (flake hunt under load: 1 in 20 had no state yet)
        assert wait_for(lambda: states[-1][1].t_s - t_dev0 >= 0.3, 10.0)
        after = [(w, s) for w, s in states if w > t_lost]
        # force gone within 100 ms of losing the host
        faded = [s for _, s in after if s.t_s - t_dev0 >= 0.1]
        assert faded and all(abs(s.force_ref_N) < 0.5 for s in faded)


def _observer_router(ep: str):
    """The observer listens (the lever and the host connect to it)."""
    return open_bus(BusConfig(run="links", listen=(ep,)))


def test_through_a_router_process_with_client_sessions():
    """Several machines: a router (`python -m cosim.bus`), lever and host as Zenoh clients."""
    import subprocess
    import sys

    from tests.cosim.busutil import stop

    ep = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen(
        [sys.executable, "-m", "cosim.bus", "--listen", ep, "--run", "links"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    port = int(ep.rsplit(":", 1)[1])

    def router_up() -> bool:
        import socket

        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", port)) == 0

    try:
        assert wait_for(router_up, LEVER_UP_S)
        with (
            lever_process(ep, "links", "--mode", "lockstep", "--zenoh-mode", "client"),
            open_bus(BusConfig(run="links", mode="client", connect=(ep,))) as bus,
        ):
            # what is tested is the route and the answers, not the reply timeout (2 s by
            # default; test_lockstep_lever_kill9_... tests it): a generous deadline, since a
            # starved lever once answered a step later than 2 s (flake hunt, load ~15)
            link = LockstepLink(bus, reply_timeout_s=30.0)
            assert link.wait_for_lever(LEVER_UP_S)
            ref = build(LeverControllerSpec())
            for k in range(20):
                t = k / 100
                got = link.exchange(k, t, powertrain(t), intent(t))
                assert got == ref.exchange(k, t, powertrain(t), intent(t), True)[1]
            link.close()
    finally:
        stop(router)
