"""Fuzzing: 1,000 random and malformed payloads on every key the host, the lever controller and
the web view subscribe to; no crash, every payload counted as a rejection under its key, service
goes on.

The bus tests here are `parallel` (docs/testing.md, "Phases"): they judge no timing. Every wait
is an event with a generous deadline (a matched subscription, a linked peer, a token, the
receiver's own count, an answer or a host event that was sent behind every bad payload on the
same link), and each asserts counts, not durations; a flake hunt on 2 workers under two CPU
hogs passed them (issue 14)."""

from __future__ import annotations

import json
import random
import signal
import time
from contextlib import contextmanager

import msgspec
import pytest

from cosim.bus import BusConfig, open_bus
from cosim.contracts import messages
from cosim.contracts.messages import (
    Command,
    Event,
    HapticScene,
    LeverIntent,
    LeverReply,
    LeverState,
    LeverStep,
)
from cosim.host.links import LockstepLink, RealtimeLink
from tests.conftest import free_port
from tests.cosim.busutil import LEVER_UP_S, START_S, intent, lever_process, powertrain, wait_for

N = 1000


def _state() -> LeverState:
    return LeverState(
        position_m=0.05, velocity_m_s=0.0, force_meas_N=1.0, force_ref_N=1.0, motor_force_N=1.0
    )


EXAMPLES: dict[type, msgspec.Struct] = {
    LeverState: _state(),
    HapticScene: HapticScene(friction=messages.Friction(), bumps=(messages.Bump(),)),
    LeverIntent: LeverIntent(position_m=0.05),
    LeverStep: LeverStep(step=3, powertrain=powertrain(0.03), intent=intent(0.03)),
    LeverReply: LeverReply(step=3, scene=HapticScene(), state=_state()),
    Command: Command(name="speed", value="2"),
}


def bad_payloads(
    kind: type, n: int, seed: int, example: msgspec.Struct | None = None
) -> list[bytes]:
    """n payloads none of which is a valid `kind`: random bytes, junk JSON, and valid
    messages broken one way (a required field missing, mistyped, an unknown field, another
    schema, truncated, a non-finite number)."""
    rng = random.Random(seed)
    good = msgspec.to_builtins(example if example is not None else EXAMPLES[kind])
    required = [f.name for f in msgspec.structs.fields(kind) if f.required]
    names = list(good)
    out: list[bytes] = []
    while len(out) < n:
        case = rng.randrange(9)
        msg = json.loads(json.dumps(good))
        if case == 0:
            p = rng.randbytes(rng.randrange(0, 300))
        elif case == 1:
            p = json.dumps(
                rng.choice([None, 1, -2.5, "x" * rng.randrange(50), [1, 2], True])
            ).encode()
        elif case == 2:
            if not required:
                continue
            del msg[rng.choice(required)]
            p = json.dumps(msg).encode()
        elif case == 3:
            msg[rng.choice(names)] = {"not": ["a", "valid", "value"]}
            p = json.dumps(msg).encode()
        elif case == 4:
            msg[f"unknown_{rng.randrange(1000)}"] = rng.random()
            p = json.dumps(msg).encode()
        elif case == 5:
            msg["schema"] = rng.choice([0, 2, 99, -1, 2**40])
            p = json.dumps(msg).encode()
        elif case == 6:
            full = json.dumps(msg).encode()
            p = full[: rng.randrange(0, len(full) - 1)]
        elif case == 7:
            key = rng.choice([k for k in names if isinstance(good[k], float)] or ["t_s"])
            p = (
                json.dumps(msg)
                .replace(f'"{key}": {json.dumps(good[key])}', f'"{key}": 1e999')
                .encode()
            )
            if p == json.dumps(msg).encode():
                continue
        else:
            p = b"[" * rng.randrange(1, 5000) + b"]" * rng.randrange(0, 10)
        try:
            messages.decode(kind, p)
        except messages.DecodeError:
            out.append(p)  # only payloads that really are invalid
    return out


@contextmanager
def _attacking(ep: str, run: str, targets: dict[str, type], seed: int = 1, peers: int = 1):
    """Publish N bad payloads on every target key from a new peer that connects to `ep`; the
    attacker's session stays open for the body of the `with` (closing it at once could drop
    what is still queued), so the caller reads the counts inside it.

    `peers`: the sessions it must be linked to first. Zenoh peers do not forward for each
    other: until gossip has linked the attacker directly to a peer in another process (the
    lever), messages to it are lost, although the subscription already matches."""
    with open_bus(BusConfig(run=run, connect=(ep,))) as atk:
        assert wait_for(lambda: len(atk.session.info.peers_zid()) >= peers, 30.0)
        for i, (key, kind) in enumerate(targets.items()):
            pub = atk.publisher(key, kind, reliable=True)
            assert pub.wait_matching(10.0), key  # puts before that would reach no one
            for p in bad_payloads(kind, N, seed + i):
                pub.put_raw(p)
        yield atk


def _attack(ep: str, run: str, targets: dict[str, type], until, seed: int = 1) -> None:
    """`_attacking`, the session closed once `until()` holds (the receiver counted them all)."""
    with _attacking(ep, run, targets, seed):
        assert wait_for(until, 30.0)


def test_generator_makes_only_invalid_payloads():
    for kind in EXAMPLES:
        ps = bad_payloads(kind, 200, 0)
        assert len(ps) == 200 and len(set(ps)) > 100
        for p in ps:
            with pytest.raises(messages.DecodeError):
                messages.decode(kind, p)


@pytest.mark.bus
@pytest.mark.parallel  # counts only, on events (module docstring)
def test_host_side_survives_and_counts_every_bad_payload():
    ep = f"tcp/127.0.0.1:{free_port()}"
    with open_bus(BusConfig(run="fz", listen=(ep,))) as bus:
        lock = LockstepLink(bus)  # subscribes lever/reply
        rt = RealtimeLink(bus, publish_powertrain=False)  # lever/state, lever/scene
        k = bus.keys
        targets = {k.reply: LeverReply, k.state: LeverState, k.scene: HapticScene}

        def counted(keys) -> bool:
            lock.pump()  # the replies, states and scenes wait in channels the host reads (at
            rt.pump()  # each exchange, or now and then while paused): read them
            return all(bus.stats.get(t).rejected >= N for t in keys)

        _attack(ep, "fz", targets, until=lambda: counted(targets))
        for key in targets:
            ok = wait_for(lambda key=key: counted([key]), 30.0)
            assert ok, (key, bus.stats.snapshot()["keys"])
            st = bus.stats.get(key)
            assert st.rejected == N and st.received == N and st.last_reason
        assert rt.exchange(0, 0.0, powertrain(0.0), None) is None  # nothing valid arrived
        assert lock.last_state is None
        lock.close()
        rt.close()


def _stop_and_stats(proc) -> dict:
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=15)
    assert proc.returncode == 0
    return json.loads(out.decode().strip().splitlines()[-1])


@pytest.mark.bus
@pytest.mark.parallel  # counts only, on events (module docstring)
@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_lever_side_survives_and_counts_every_bad_payload(mode):
    """Slow: a `cosim lever` process (its start-up: the token, the kernel loaded) and 1,000 bad
    payloads on each key it reads, all counted before it is stopped."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    with open_bus(BusConfig(run="fz", listen=(ep,))) as bus:
        k = bus.keys
        targets: dict[str, type] = {k.step: LeverStep}
        if mode == "realtime":  # the cue logic reads cmd/speed, the simulated device the
            # scene (other sessions') and the intent; it gives its states to the cue logic
            # directly, not on the bus (lever/state is read only with --device external)
            targets.update({k.scene: HapticScene, k.intent: LeverIntent, k.cmd("speed"): Command})
        with lever_process(ep, "fz", "--mode", mode, "--json") as proc:
            watch = bus.watch("lever")
            assert watch.wait_alive(LEVER_UP_S)
            with _attacking(ep, "fz", targets, peers=2) as atk:  # linked to this test's
                # session and the lever. Still serving: a valid exchange is answered. It goes
                # from the attacker's session, behind every bad payload on the same link (one
                # FIFO, dispatched in order), so its answer proves they have all arrived; from
                # this test's session it could overtake them (CI: 395 of 1,000 counted).
                link = (LockstepLink if mode == "lockstep" else RealtimeLink)(atk)
                assert link.wait_for_lever(LEVER_UP_S)
                if mode == "lockstep":
                    assert link.exchange(0, 0.0, powertrain(0.0), intent(0.0)) is not None
                else:
                    # real time: a lever state proves nothing (the device publishes its own);
                    # the answer is a scene labelled with this request's time, which only
                    # the request put behind the bad payloads can have made
                    t_req = 0.5

                    def answered() -> bool:
                        link.exchange(50, t_req, powertrain(t_req), intent(t_req))
                        return link.last_scene is not None and link.last_scene.t_s == t_req

                    assert wait_for(answered, 30.0)
                stats = _stop_and_stats(proc)  # the counts, read while the attacker is there
            link.close()
        per_key = stats["bus"]["keys"]
        for key in targets:
            assert per_key[key]["rejected"] == N, (key, per_key[key])


@pytest.mark.bus
@pytest.mark.parallel  # counts only, on events (module docstring)
def test_web_view_process_side_survives_and_counts_every_bad_payload():
    """The web view's bus side (web.live.LiveLink) reads host/events, the host's frames
    (host/observer: the run's streams in one) and cmd/*."""
    live = pytest.importorskip("web.live")
    view_mod = pytest.importorskip("web.view")
    from cosim.contracts.messages import AircraftState

    examples = {
        AircraftState: AircraftState(
            east_m=0.0, north_m=0.0, up_m=0.0, lat_deg=46.0, lon_deg=15.0, roll_rad=0.0,
            pitch_rad=0.0, heading_rad=0.0, tas_m_s=0.0, cas_m_s=0.0, climb_m_s=0.0,
            on_ground=True, phase="takeoff",
        ),
        Event: Event(kind="phase", detail="climb"),
        Command: Command(name="pause"),
        messages.PowertrainState: powertrain(0.0),
    }  # fmt: skip
    examples[messages.ObserverFrame] = messages.ObserverFrame(
        aircraft=examples[AircraftState], powertrain=powertrain(0.0)
    )
    ep = f"tcp/127.0.0.1:{free_port()}"
    with open_bus(BusConfig(run="fzw", listen=(ep,))) as bus:
        link = live.LiveLink(bus.cfg, view_mod.View(), bus=bus)
        k = bus.keys
        targets = {f"{k.prefix}/{name}": kind for name, kind in view_mod.LIVE_TOPICS.items()}
        targets[k.cmd("pause")] = Command
        with open_bus(BusConfig(run="fzw", connect=(ep,))) as atk:
            assert wait_for(lambda: len(atk.session.info.peers_zid()) >= 1, 30.0)
            for i, (key, kind) in enumerate(targets.items()):
                pub = atk.publisher(key, kind, reliable=True)
                assert pub.wait_matching(30.0), key
                for p in bad_payloads(kind, N, 40 + i, example=examples.get(kind)):
                    pub.put_raw(p)
            # wait while the attacker's session is open (closing it could drop the queue)
            wait_for(lambda: all(bus.stats.get(t).rejected >= N for t in targets), 30.0)
        for key in targets:
            ok = wait_for(lambda key=key: bus.stats.get(key).rejected >= N, 30.0)
            assert ok and bus.stats.get(key).rejected == N, (key, bus.stats.snapshot()["keys"])
        link.sync_stats()
        link.close()


@pytest.mark.bus
@pytest.mark.parallel  # counts only, on events (module docstring); paused while attacked
def test_the_mission_host_process_survives_and_counts_every_bad_payload():
    """`cosim run` itself (a real-time host with its lever controller): 1,000 bad payloads on
    each key only the host reads, run control (cmd/*) and the virtual lever's intent; the run
    flies on to its end and its summary counts every one under its key. Slow: the short
    mission in real time at x4 (about 10 s), a host process and its lever controller."""
    import subprocess
    import sys

    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    proc = subprocess.Popen(
        [
            sys.executable, "-m", "cosim", "run", "short", "--mode", "realtime", "--speed", "4",
            "--no-web", "--no-record", "--json", "--max-time", "40", "--listen", ep,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        with open_bus(BusConfig(run="default", connect=(ep,))) as watch_bus:
            # the host reads run control once its lever controller is up (hang guards: a
            # start beside ./test's computing phase-1 workers can take a minute)
            assert watch_bus.watch("host").wait_alive(START_S)
            assert watch_bus.watch("lever").wait_alive(LEVER_UP_S)
            k = watch_bus.keys
        targets = {k.cmd("pause"): Command, k.cmd("speed"): Command, k.intent: LeverIntent}
        with open_bus(BusConfig(run="default", connect=(ep,))) as atk:
            assert wait_for(lambda: len(atk.session.info.peers_zid()) >= 1, 30.0)
            events = atk.queue(k.events, Event, 4096)

            def command(name: str) -> None:
                pub = atk.publisher(k.cmd(name), Command, reliable=True)
                assert pub.wait_matching(30.0), name
                pub.put(Command(name=name))

            # paused first: the run cannot end (its 10 s of wall time) while payloads are in
            # flight, however slowly this loaded machine delivers them
            command("pause")
            assert _host_event(events, "pause"), "the host did not pause"
            for i, (key, kind) in enumerate(targets.items()):
                pub = atk.publisher(key, kind, reliable=True)
                assert pub.wait_matching(30.0), key
                for p in bad_payloads(kind, N, 60 + i):
                    pub.put_raw(p)
            # resumed from the same session, behind every bad payload on one link (dispatched
            # in order, each counted on arrival): the host's "resume" proves they are all in
            command("resume")
            assert _host_event(events, "resume"), "the host did not resume"
            out, err = proc.communicate(timeout=120)  # the run's end: its summary counts
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err.decode()
    summary = json.loads(out.decode().strip().splitlines()[-1])
    per_key = summary["bus"]["messages"]["keys"]
    for key in targets:
        assert per_key[key]["rejected"] == N, (key, per_key.get(key))
    assert summary["sim_time_s"] == pytest.approx(40.0)


def _host_event(events, kind: str, timeout_s: float = 60.0) -> bool:
    """Until the host publishes an Event of `kind` on host/events (a generous deadline)."""
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        ev = events.get(left)
        if ev is not None and ev.kind == kind:
            return True
    return False
