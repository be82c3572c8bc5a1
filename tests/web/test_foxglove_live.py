"""Live streaming to Foxglove (web/foxglove_live.py, `cosim foxglove`): the host's frames and
events, read from real Zenoh sessions on 127.0.0.1, served on the Foxglove SDK's WebSocket
server, and read back by a client of the protocol's own (the `websockets` library, the
subprotocol `foxglove.sdk.v1`): what Foxglove itself is sent."""

from __future__ import annotations

import asyncio
import json
import signal
import socket
import struct
import subprocess
import sys
import time

import msgspec
import pytest
import websockets

from cosim.bus import BusConfig, open_bus
from cosim.contracts.keys import keys
from cosim.contracts.messages import Event, LeverState, ObserverFrame, PowertrainState
from tests.conftest import free_port
from tests.web.test_view import ac, lv, pt
from web import foxglove as layout
from web.foxglove_live import FoxgloveBridge

pytestmark = pytest.mark.bus

SUBPROTOCOL = "foxglove.sdk.v1"
TOPICS = 6
"""The topics a bridge advertises: five parts of the frames and the events."""


class Client:
    """A Foxglove WebSocket client: the server's infos, its channels (advertised), and every
    message of the channels it subscribed to, as (topic, log time ns, payload bytes); `seq`
    has both in the order they came ("info", session id) / ("msg", topic, log time ns)."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.infos: list[dict] = []
        self.channels: dict[int, dict] = {}
        self.messages: list[tuple[str, int, bytes]] = []
        self.seq: list[tuple] = []
        self._subs: dict[int, int] = {}

    async def _recv(self, ws, until, guard_s: float = 30.0) -> None:
        """Receive until `until()` holds, or `guard_s` has passed (a hang guard, not a timing:
        the caller checks what came)."""
        deadline = time.monotonic() + guard_s
        while not until() and time.monotonic() < deadline:
            try:
                m = await asyncio.wait_for(ws.recv(), 0.2)
            except TimeoutError:
                continue
            except websockets.ConnectionClosed:  # the server stopped (its run ended)
                return
            if isinstance(m, str):
                d = json.loads(m)
                if d["op"] == "serverInfo":
                    self.infos.append(d)
                    self.seq.append(("info", d["sessionId"]))
                elif d["op"] == "advertise":
                    self.channels.update({c["id"]: c for c in d["channels"]})
            elif m[0] == 1:  # message data: subscription id, log time, payload
                sub, t_ns = struct.unpack_from("<IQ", m, 1)
                topic = self.channels[self._subs[sub]]["topic"]
                self.messages.append((topic, t_ns, m[13:]))
                self.seq.append(("msg", topic, t_ns))

    async def session(self, probe, *steps) -> None:
        """Connect, take the advertisements, subscribe to every channel; `probe(i)` (a frame put
        on the bus) until a message comes (the subscription holds). A last probe, `probe(-1)`,
        gives the (topic, log time) of the last message it makes: once that has come, all the
        probes' messages have (one server queue, in order), and the record starts afresh. Then
        each step `(then, until)`: `then()` (the puts), and receive until `until(self)`."""
        async with websockets.connect(self.url, subprotocols=[SUBPROTOCOL]) as ws:
            await self._recv(ws, lambda: len(self.channels) >= TOPICS)
            self._subs = {i: cid for i, cid in enumerate(self.channels)}
            subs = [{"id": i, "channelId": cid} for i, cid in self._subs.items()]
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            for i in range(600):
                if probe(i) is None:
                    break  # nothing to probe with: the messages are the test's
                await self._recv(ws, lambda: bool(self.messages), 0.5)
                if self.messages:
                    fence = probe(-1)
                    came = lambda f=fence: any(m[:2] == f for m in self.messages)  # noqa: E731
                    await self._recv(ws, came)
                    assert came(), "the fence never came"
                    self.messages, self.seq = [], []
                    break
            else:
                raise AssertionError("no message came for the subscription")
            for then, until in steps:
                then()
                await self._recv(ws, lambda u=until: u(self))

    def of(self, topic: str) -> list[tuple[int, bytes]]:
        return [(t, p) for k, t, p in self.messages if k == topic]


@pytest.mark.parallel  # counts only: no timing is judged
def test_a_runs_frames_and_events_reach_a_foxglove_client_once_each_part():
    ep = f"tcp/127.0.0.1:{free_port()}"
    host = open_bus(BusConfig(run="fx1", listen=(ep,)))
    bridge = FoxgloveBridge(BusConfig(run="fx1", connect=(ep,)), port=free_port()).start()
    k = host.keys
    try:
        frames = host.publisher(k.observer, ObserverFrame, reliable=True)
        events = host.publisher(k.events, Event, reliable=True)
        assert frames.wait_matching(30.0) and events.wait_matching(30.0)
        p2 = pt(2.0, soc=0.7)

        def frame(t, run=1, **parts):
            frames.put(ObserverFrame(t_s=t, run=run, aircraft=ac(t, 0.0), powertrain=pt(t),
                                     **parts))  # fmt: skip

        def probe(i):  # run 1 at 1.0 + i ms (the fence at 1.9 s): every part new each time
            t = 1.9 if i < 0 else 1.0 + i * 1e-3
            frame(t)
            return (k.powertrain, int(t * 1e9))  # its last part's message

        def run1() -> None:
            frames.put(ObserverFrame(t_s=2.0, run=1, aircraft=ac(2.0, 0.0), powertrain=p2,
                                     state=lv(2.0, 0.06, seq=1)))  # fmt: skip
            # the next frame repeats every part (none is new): nothing goes out for it
            frames.put(ObserverFrame(t_s=2.1, run=1, aircraft=ac(2.0, 0.0), powertrain=p2,
                                     state=lv(2.0, 0.06, seq=1)))  # fmt: skip
            events.put(Event(t_s=2.05, kind="phase", detail="cruise"))
            events.put(Event(t_s=-1.0, kind="phase", detail="before time"))  # no log time

        def reset() -> None:  # run 2 starts: its start event first, its time again from 0
            events.put(Event(t_s=0.0, kind="start", detail="default", value=2.0))

        def run2() -> None:
            frame(2.2, run=1)  # the old run's frame, read after the new run's start: dropped
            frame(-0.5, run=2)  # valid, but no log time: skipped, the stream goes on
            frames.put(ObserverFrame(t_s=0.6, run=2, aircraft=ac(0.6, 0.0),
                                     powertrain=pt(0.6, soc=0.9)))  # fmt: skip

        def new_host() -> None:  # a new host process (its seq from 0), its start event missed
            other = host.publisher(k.observer, ObserverFrame, reliable=True)
            assert other.wait_matching(30.0)
            other.put(ObserverFrame(t_s=0.3, run=1, aircraft=ac(0.3, 0.0), powertrain=pt(0.3)))

        def came(topic, t_ns):
            return lambda c: any(t == t_ns for t, _ in c.of(topic))

        client = Client(bridge.url)
        asyncio.run(client.session(
            probe,
            (run1, lambda c: came(k.powertrain, 2_000_000_000)(c)
                             and came(k.events, 2_049_999_999)(c)),
            (reset, lambda c: came(k.events, 0)(c) and len(c.infos) == 2),
            (run2, came(k.powertrain, 600_000_000)),
            (new_host, lambda c: came(k.powertrain, 300_000_000)(c) and len(c.infos) == 3),
        ))  # fmt: skip
    finally:
        bridge.close()
        host.close()
    assert "time" in client.infos[0]["capabilities"]
    topics = {c["topic"]: c for c in client.channels.values()}
    for key, schema in ((k.powertrain, "PowertrainState"), (k.state, "LeverState"),
                        (k.aircraft, "AircraftState"), (k.scene, "HapticScene"),
                        (k.intent, "LeverIntent"), (k.events, "Event")):  # fmt: skip
        assert topics[key]["schemaName"] == schema and topics[key]["encoding"] == "json"
    # the shipped layout's topics are all advertised live (the same as a recording's)
    for _, _, series in layout.PLOTS:
        for key, _, _ in series:
            assert f"flightdeck/fx1/{key}" in topics, key
    power = client.of(k.powertrain)
    assert [t for t, _ in power] == [2_000_000_000, 600_000_000, 300_000_000], client.seq
    assert msgspec.json.decode(power[0][1], type=PowertrainState) == p2
    state = client.of(k.state)
    assert len(state) == 1 and msgspec.json.decode(state[0][1], type=LeverState).position_m == 0.06
    # 2.05 s truncated to ns, as a recording's log times are
    assert [t for t, _ in client.of(k.events)] == [2_049_999_999, 0]
    # the new run cleared the session: a new server info, of a new session id (the SDK sends it
    # on its control queue, the messages on another: it may come after the start event's); the
    # new host's run 1 (lower than 2) cleared it again and was streamed
    assert len(client.infos) == 3 and ("msg", k.events, 0) in client.seq
    assert client.infos[0]["sessionId"] != client.infos[1]["sessionId"]
    assert bridge.sessions == 2 and not bridge.errors
    assert bridge.skipped == {k.events: 1, k.aircraft: 1, k.powertrain: 1}


@pytest.mark.process
def test_cosim_foxglove_serves_a_run_and_refuses_a_taken_port():
    ep = f"tcp/127.0.0.1:{free_port()}"
    host = open_bus(BusConfig(run="fx2", listen=(ep,)))
    port = free_port()
    cmd = [sys.executable, "-m", "cosim", "foxglove", "--run", "fx2", "--connect", ep,
           "--port", str(port), "--json"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        frames = host.publisher(host.keys.observer, ObserverFrame, reliable=True)
        assert frames.wait_matching(60.0)
        deadline = time.monotonic() + 60
        while True:  # until its server listens (its bus readers are declared before it)
            try:
                socket.create_connection(("127.0.0.1", port), 1.0).close()
                break
            except OSError:
                assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
                time.sleep(0.1)  # polling interval: until it listens
        taken = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert taken.returncode == 2 and "Traceback" not in taken.stderr
        assert f"cannot serve Foxglove on 127.0.0.1:{port}" in taken.stderr
        client = Client(f"ws://127.0.0.1:{port}")
        power = host.keys.powertrain

        def probe(i):  # at 1 + i s (the fence at 1000 s)
            t = 1000.0 if i < 0 else 1.0 + i
            frames.put(ObserverFrame(t_s=t, run=1, aircraft=ac(t, 0.0), powertrain=pt(t)))
            return (power, int(t * 1e9))

        asyncio.run(client.session(probe, (lambda: probe(100), lambda c: bool(c.of(power)))))
        proc.send_signal(signal.SIGINT)  # as Ctrl-C ends it
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        host.close()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and f"on ws://127.0.0.1:{port}" in err
    assert [t for t, _ in client.of(host.keys.powertrain)] == [101_000_000_000]
    logged = json.loads(out.strip().splitlines()[-1])["logged"][host.keys.powertrain]
    assert logged >= 2  # the probe's and the one after it


@pytest.mark.process
def test_cosim_run_foxglove_streams_the_run_and_stops_with_it():
    """`cosim run --foxglove PORT`: a real-time run (x2) with its lever controller, streamed by
    the `cosim foxglove` it starts (the run flies once it listens); every part of the frames
    comes, in time order, and the server ends with the run. The in-process mode, which has no
    bus, and the web view's port are refused before anything starts."""
    for args, why in ((["--mode", "in-process", "--foxglove", "8765"], "in-process mode has no bus"),
                      (["--foxglove", "8080", "--web-port", "8080"], "the web view's port")):  # fmt: skip
        refused = subprocess.run([sys.executable, "-m", "cosim", "run", *args],
                                 capture_output=True, text=True, timeout=60)  # fmt: skip
        assert refused.returncode == 2 and why in refused.stderr, refused.stderr
    port = free_port()
    cmd = [sys.executable, "-m", "cosim", "run", "default", "--mode", "realtime", "--speed", "2",
           "--no-web", "--no-record", "--max-time", "16", "--foxglove", str(port), "--json"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    client = Client(f"ws://127.0.0.1:{port}")
    k = keys("default")
    try:
        deadline = time.monotonic() + 120
        while True:  # until the run has started its server
            try:
                asyncio.run(client.session(lambda i: None, (lambda: None,
                                           lambda c: len(c.of(k.powertrain)) >= 60)))  # fmt: skip
                break
            except OSError:
                assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
                time.sleep(0.2)  # polling interval: until the server listens
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0 and "Traceback" not in err, err
    assert json.loads(out.strip().splitlines()[-1])["sim_time_s"] >= 15.9  # flown to its end
    for key in (k.aircraft, k.powertrain, k.state, k.scene):
        times = [t for t, _ in client.of(key)]
        assert len(times) >= 20, (key, len(times))  # 60 powertrain states: 2 s of flight
        assert times == sorted(times)
    with pytest.raises(OSError):  # the server went with the run
        asyncio.run(
            Client(f"ws://127.0.0.1:{port}").session(lambda i: None, (lambda: None, lambda c: True))
        )


@pytest.mark.process
def test_a_foxglove_server_that_exits_before_listening_fails_the_run_with_its_reason():
    """`cosim run --foxglove`'s wait (cosim.host.control.wait_for_foxglove) on a real `cosim
    foxglove` that cannot start (here a port out of range): the run's error names the server
    and carries its last line, instead of a run streaming to nobody."""
    from cosim.contracts.errors import UserError
    from cosim.host import processes
    from cosim.host.control import wait_for_foxglove

    proc = processes.spawn(["foxglove", "--port", "0"], "the Foxglove server")
    try:
        with pytest.raises(UserError) as err:
            wait_for_foxglove(proc, free_port())
    finally:
        processes.stop_all([proc])
    assert "the Foxglove server (cosim foxglove) did not start" in str(err.value)
    assert "--port 0: must be in 1..65535" in str(err.value)
