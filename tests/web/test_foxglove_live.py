"""Live streaming to Foxglove (web/foxglove_live.py, `cosim foxglove`): the host's frames and
events, read from real Zenoh sessions on 127.0.0.1, served on the Foxglove SDK's WebSocket
server, and read back by a client of the protocol's own (the `websockets` library, the
subprotocol `foxglove.sdk.v1`): what Foxglove itself is sent."""

from __future__ import annotations

import asyncio
import json
import struct
import subprocess
import sys
import time

import msgspec
import pytest
import websockets

from cosim.bus import BusConfig, open_bus
from cosim.contracts.messages import Event, LeverState, ObserverFrame, PowertrainState
from tests.conftest import free_port
from tests.web.test_view import ac, lv, pt
from web import foxglove as layout
from web.foxglove_live import FoxgloveBridge

pytestmark = [pytest.mark.bus, pytest.mark.parallel]  # counts only: no timing is judged

SUBPROTOCOL = "foxglove.sdk.v1"


class Client:
    """A Foxglove WebSocket client: the server's info, its channels (advertised), and every
    message of the channels it subscribed to, as (topic, log time ns, payload bytes)."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.infos: list[dict] = []
        self.channels: dict[int, dict] = {}
        self.messages: list[tuple[str, int, bytes]] = []
        self._subs: dict[int, int] = {}

    async def _recv(self, ws, until_s: float) -> None:
        while time.monotonic() < until_s:
            try:
                m = await asyncio.wait_for(ws.recv(), max(until_s - time.monotonic(), 0.01))
            except TimeoutError:
                return
            if isinstance(m, str):
                d = json.loads(m)
                if d["op"] == "serverInfo":
                    self.infos.append(d)
                elif d["op"] == "advertise":
                    self.channels.update({c["id"]: c for c in d["channels"]})
            elif m[0] == 1:  # message data: subscription id, log time, payload
                sub, t_ns = struct.unpack_from("<IQ", m, 1)
                self.messages.append((self.channels[self._subs[sub]]["topic"], t_ns, m[13:]))

    async def session(self, then, wait_s: float = 3.0) -> None:
        """Connect, take the advertisements, subscribe to every channel, run `then()` (puts on
        the bus), and receive for `wait_s`."""
        async with websockets.connect(self.url, subprotocols=[SUBPROTOCOL]) as ws:
            await self._recv(ws, time.monotonic() + 1.0)
            self._subs = {i: cid for i, cid in enumerate(self.channels)}
            subs = [{"id": i, "channelId": cid} for i, cid in self._subs.items()]
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            await asyncio.sleep(0.3)  # the subscription taken before the puts
            then()
            await self._recv(ws, time.monotonic() + wait_s)

    def of(self, topic: str) -> list[tuple[int, bytes]]:
        return [(t, p) for k, t, p in self.messages if k == topic]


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

        def flight() -> None:
            frames.put(ObserverFrame(t_s=2.0, run=1, aircraft=ac(2.0, 0.0), powertrain=p2,
                                     state=lv(2.0, 0.06, seq=1)))  # fmt: skip
            # the next frame repeats every part (none is new): nothing goes out for it
            frames.put(ObserverFrame(t_s=2.1, run=1, aircraft=ac(2.0, 0.0), powertrain=p2,
                                     state=lv(2.0, 0.06, seq=1)))  # fmt: skip
            events.put(Event(t_s=2.05, kind="phase", detail="cruise"))
            # a reset: the next run's time starts again
            frames.put(
                ObserverFrame(t_s=0.5, run=2, aircraft=ac(0.5, 0.0), powertrain=pt(0.5, soc=0.9))
            )

        client = Client(bridge.url)
        asyncio.run(client.session(flight))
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
    assert [t for t, _ in power] == [2_000_000_000, 500_000_000]
    assert msgspec.json.decode(power[0][1], type=PowertrainState) == p2
    state = client.of(k.state)
    assert len(state) == 1 and msgspec.json.decode(state[0][1], type=LeverState).position_m == 0.06
    (ev,) = client.of(k.events)
    assert ev[0] == int(2.05 * 1e9) and json.loads(ev[1])["detail"] == "cruise"
    # the new run cleared the session (a new server info, a new session id) before its frame
    assert len(client.infos) == 2 and client.infos[0]["sessionId"] != client.infos[1]["sessionId"]
    assert bridge.sessions == 1 and bridge.logged[k.powertrain] == 2


@pytest.mark.process
def test_cosim_foxglove_serves_a_run_and_refuses_a_taken_port():
    ep = f"tcp/127.0.0.1:{free_port()}"
    host = open_bus(BusConfig(run="fx2", listen=(ep,)))
    port = free_port()
    cmd = [sys.executable, "-m", "cosim", "foxglove", "--run", "fx2", "--connect", ep,
           "--port", str(port), "--duration", "8", "--json"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        frames = host.publisher(host.keys.observer, ObserverFrame, reliable=True)
        assert frames.wait_matching(60.0)
        taken = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert taken.returncode == 2 and "Traceback" not in taken.stderr
        assert f"cannot serve Foxglove on 127.0.0.1:{port}" in taken.stderr
        client = Client(f"ws://127.0.0.1:{port}")
        asyncio.run(
            client.session(
                lambda: frames.put(
                    ObserverFrame(t_s=1.0, run=1, aircraft=ac(1.0, 0.0), powertrain=pt(1.0))
                )
            )
        )
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        host.close()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and f"on ws://127.0.0.1:{port}" in err
    assert [t for t, _ in client.of(host.keys.powertrain)] == [1_000_000_000]
    assert json.loads(out.strip().splitlines()[-1])["logged"][host.keys.powertrain] == 1


@pytest.mark.process
def test_cosim_run_foxglove_streams_the_run_and_stops_with_it():
    """`cosim run --foxglove PORT`: a real-time run (x2) with its lever controller, streamed by
    the `cosim foxglove` it starts; every part of the frames comes at the frames' rate, and the
    server ends with the run. The in-process mode, which has no bus, is refused."""
    refused = subprocess.run(
        [sys.executable, "-m", "cosim", "run", "--mode", "in-process", "--foxglove", "8765"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert refused.returncode == 2 and "in-process mode has no bus" in refused.stderr
    port = free_port()
    cmd = [sys.executable, "-m", "cosim", "run", "default", "--mode", "realtime", "--speed", "2",
           "--no-web", "--no-record", "--max-time", "16", "--foxglove", str(port), "--json"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    client = Client(f"ws://127.0.0.1:{port}")
    try:
        deadline = time.monotonic() + 60
        while True:  # until the run has started its server
            try:
                asyncio.run(client.session(lambda: None, wait_s=2.0))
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
    by_topic: dict[str, list[int]] = {}
    for key, t_ns, _ in client.messages:
        by_topic.setdefault(key.split("/", 2)[2], []).append(t_ns)
    for key in ("host/aircraft", "host/powertrain", "lever/state", "lever/scene"):
        times = by_topic.get(key, [])
        assert len(times) >= 20, (key, len(times))  # 2 s of x2 at 30 Hz: ~120
        assert times == sorted(times)
    with pytest.raises(OSError):  # the server went with the run
        asyncio.run(Client(f"ws://127.0.0.1:{port}").session(lambda: None, wait_s=0.1))
