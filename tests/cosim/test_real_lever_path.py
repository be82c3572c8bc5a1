"""The host checks the lever device it flies: its token, its position range, one device a run.

Real processes on loopback: `cosim run --lever external` (the README's recipe) and a device
from tests/cosim/bad_lever_device.py (the minimal example with one fault) or the example
itself; the test process watches the bus as an observer and plays the pilot's hand (the
example's stand-in handle follows lever/intent). Slow: each test flies seconds of simulated
time in real time, with its host, lever controller and device processes. A fault begins on an
event (SIGUSR1 to the device once the host flies it), and a run that has shown what its test
asserts is ended as Ctrl-C ends one (SIGINT: the recording closed, the summary so far printed),
so no test waits out a fixed flight.
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from cosim.bus import BusConfig, open_bus
from cosim.contracts.messages import (
    Event,
    HapticScene,
    LeverIntent,
    LeverState,
    ObserverFrame,
    PowertrainState,
)
from cosim.host.recording import read_recording
from lever.mapping import PowerLeverMap
from tests.conftest import free_port
from tests.hardware import as_hardware

ROOT = Path(__file__).resolve().parents[2]
BAD = Path(__file__).with_name("bad_lever_device.py")
EXAMPLE = ROOT / "docs" / "examples" / "minimal_lever_device.py"
TARGET_M = 0.120
"""Where the hand holds the lever: 120 mm demands ~156 kW (lever/mapping.py)."""

pytestmark = [pytest.mark.bus, pytest.mark.slow]


class Flight:
    """`cosim run --lever external` on a free port, a device, and an observer on the bus."""

    def __init__(
        self,
        tmp_path: Path,
        device_cmd: list[str],
        max_time_s: float = 12.0,
    ) -> None:
        self.second_sender = threading.Event()
        """Once set, the observer sends scenes too (a second scene sender on the run)."""
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.rec = tmp_path / "flight.mcap"
        self.host = subprocess.Popen(
            [sys.executable, "-m", "cosim", "run", "--lever", "external", "--no-web",
             "--listen", self.endpoint, "--max-time", str(max_time_s), "--record",
             str(self.rec), "--json"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        self.device_cmd = [*device_cmd, "--connect", self.endpoint]
        self.device: subprocess.Popen | None = None
        self.events: list[tuple[float, Event]] = []
        self.power: list[tuple[float, float]] = []
        """(t_s, powerd_W) of every PowertrainState the host published, as they came."""
        self.frames: list[tuple[float, float | None]] = []
        """(t_s, the lever state's position_m or None) of every host/observer frame."""
        self.device_lost_s: float | None = None
        self.interrupted = False
        self._stop = threading.Event()
        self._seen = threading.Condition()

    def __enter__(self) -> Flight:
        # the device starts once the host listens (its port accepts connections)
        deadline = time.monotonic() + 60
        while True:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=1.0).close()
                break
            except OSError:
                assert self.host.poll() is None, self.host.communicate()
                assert time.monotonic() < deadline, "the host never listened"
                time.sleep(0.05)  # polling interval: until the host listens
        self.device = subprocess.Popen(  # a device: the CPU of its own (tests/hardware.py)
            as_hardware(self.device_cmd),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        self._hand = threading.Thread(target=self._observe, daemon=True)
        self._hand.start()
        return self

    def _observe(self) -> None:
        with open_bus(BusConfig(connect=(self.endpoint,))) as bus:

            def on_device(key: str, alive: bool) -> None:
                if not alive and self.device_lost_s is None:
                    self.device_lost_s = time.monotonic()

            watch = bus.watch("device", on_change=on_device)

            def on_event(m: Event, _key: str) -> None:
                with self._seen:
                    self.events.append((time.monotonic(), m))
                    self._seen.notify_all()

            def on_power(m: PowertrainState, _key: str) -> None:
                with self._seen:
                    self.power.append((m.t_s, m.powerd_W))
                    self._seen.notify_all()

            def on_frame(m: ObserverFrame, _key: str) -> None:
                with self._seen:
                    self.frames.append((m.t_s, None if m.state is None else m.state.position_m))

            bus.on_message(bus.keys.events, Event, on_event)
            bus.on_message(bus.keys.powertrain, PowertrainState, on_power)
            bus.on_message(bus.keys.observer, ObserverFrame, on_frame)
            pub = bus.publisher(bus.keys.intent, LeverIntent)
            scenes = bus.publisher(bus.keys.scene, HapticScene)
            while not self._stop.is_set() and self.host.poll() is None:
                pub.put(LeverIntent(position_m=TARGET_M, source="test"))
                if self.second_sender.is_set():
                    for _ in range(5):
                        scenes.put(HapticScene(cues=("test",)))
                        time.sleep(0.01)  # pacing: the second sender's scenes at 100 Hz
                else:
                    time.sleep(0.05)  # pacing: the hand's position at 20 Hz
            watch.undeclare()

    def wait(self, what: str, until, timeout_s: float = 120.0):
        """Wait until `until()` gives something (an event, a time) and return it: on what the
        observer received, not a fixed time (the deadline is a hang guard)."""
        deadline = time.monotonic() + timeout_s
        with self._seen:
            while not (got := until()):
                left = deadline - time.monotonic()
                assert left > 0 and self.host.poll() is None, (
                    f"no {what} in {timeout_s:g} s: {[e.kind for _, e in self.events]}"
                )
                self._seen.wait(min(left, 1.0))
        return got

    def sim_time_s(self) -> float:
        return self.power[-1][0] if self.power else 0.0

    def flying_s(self, s: float) -> float | None:
        """The simulation time once the host has flown the device `s` seconds, or None."""
        up = self.first("lever_link_up")
        return self.sim_time_s() if up and self.sim_time_s() >= up[1].t_s + s else None

    def fault(self) -> None:
        """Begin the device's fault (`--fault-on-signal`)."""
        assert self.device is not None
        self.device.send_signal(signal.SIGUSR1)

    def flown_until(self, t_s: float) -> None:
        """Wait until the host has published its state of simulation time `t_s`."""
        self.wait(f"host state at t = {t_s:.2f} s", lambda: self.sim_time_s() >= t_s)

    def interrupt(self) -> None:
        """End the run as Ctrl-C does: its summary so far, its recording closed."""
        self.interrupted = True
        self.host.send_signal(signal.SIGINT)

    def finish(self) -> dict:
        out, err = self.host.communicate(timeout=90)
        expected = 130 if self.interrupted else 0  # an interrupted run exits 130
        assert self.host.returncode == expected, err
        assert "Traceback" not in err, err
        assert out.strip(), err
        return json.loads(out)

    def first(self, kind: str) -> tuple[float, Event] | None:
        return next(((t, e) for t, e in self.events if e.kind == kind), None)

    def demands(self) -> list[tuple[float, float]]:
        return [
            (m.t_s, m.powerd_W)
            for _, _, m in read_recording(self.rec)
            if isinstance(m, PowertrainState)
        ]

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        for p in (self.host, self.device):
            if p is not None and p.poll() is None:
                if p.send_signal(signal.SIGCONT) is None:
                    p.terminate()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=10)


def test_a_device_that_drops_its_token_is_lost_at_once(tmp_path):
    # the device undeclares alive/device once flown for a second, and keeps publishing states
    """Slow: a real-time flight with a real device process, until the token's loss is seen."""
    cmd = [sys.executable, str(BAD), "--fault", "drops_token", "--fault-on-signal"]
    with Flight(tmp_path, cmd, max_time_s=120.0) as f:
        f.wait("a second flown with the device", lambda: f.flying_s(1.0))
        f.fault()
        _, lost_ev = f.wait("device_token_lost", lambda: f.first("device_token_lost"))
        f.flown_until(lost_ev.t_s + 0.5)  # the held demand's window below, flown
        f.interrupt()
        summary = f.finish()
    assert f.device_lost_s is not None, "the observer never saw alive/device go"
    lost = f.first("device_token_lost")
    assert lost is not None, [e.kind for _, e in f.events]
    # lost within the lease (500 ms): the DELETE of an undeclared token arrives in milliseconds
    # (the observer saw the host's event 9 ms after the DELETE on a quiet machine; a loaded one
    # stalls the host's loop by up to seconds, so the wall clock is only printed here) and the
    # host's very next step does not fly the lever: the fail-safe's event has the same time
    print(f"token gone -> host's event at the observer: {lost[0] - f.device_lost_s:.3f} s")
    failsafe = next(e for _, e in f.events if e.kind == "lever_lost" and e.t_s >= lost[1].t_s)
    assert failsafe.t_s - lost[1].t_s <= 0.011  # within one exchange step (10 ms)
    link = summary["bus"]["link"]
    assert link["device_alive"] is False and link["lever_lost_count"] >= 1
    # the states that went on coming were not flown: the demand was held, then ramped
    t_lost = lost[1].t_s
    before = [w for t, w in f.demands() if t_lost - 1.0 <= t < t_lost]
    after = [w for t, w in f.demands() if t_lost + 0.05 <= t < t_lost + 0.45]
    assert before and after
    assert all(w == pytest.approx(before[-1], abs=1.0) for w in after)


def test_a_position_beyond_the_stroke_is_rejected_and_the_demand_held(tmp_path):
    # 0.2 m on a 0.15 m stroke once the demand is the hand's: a state the host must not fly
    # (full power); flown until the fail-safe has ramped the demand to its safe value
    """Slow: a real-time flight with a real device process, through the whole fail-safe."""
    cmd = [sys.executable, str(BAD), "--fault", "at_0_2m", "--fault-on-signal"]
    held_W = PowerLeverMap().demand_W(TARGET_M)
    with Flight(tmp_path, cmd, max_time_s=120.0) as f:
        t_hand = f.wait(
            "the hand's demand",
            lambda: next((t for t, w in f.power if w == pytest.approx(held_W, rel=0.05)), None),
        )
        f.flown_until(t_hand + 1.0)  # a second of it: the "before" below
        f.fault()
        f.wait("the fail-safe's safe demand", lambda: f.first("failsafe_safe"))
        f.flown_until(f.sim_time_s() + 0.5)
        f.interrupt()
        summary = f.finish()
    rejected = f.first("lever_state_rejected")
    assert rejected is not None, [e.kind for _, e in f.events]
    ev = rejected[1]
    assert "position_m=0.2000 outside [-0.002, 0.152] m" in ev.detail
    assert ev.value == pytest.approx(0.2)
    assert summary["bus"]["link"]["positions_rejected"] > 100
    reasons = summary["bus"]["messages"]["keys"]["flightdeck/default/lever/state"]
    assert "outside [-0.002, 0.152] m" in reasons["last_reason"]
    demands = f.demands()
    t_bad = ev.t_s
    before = [w for t, w in demands if t_bad - 1.0 <= t < t_bad]
    assert before and before[-1] == pytest.approx(held_W, rel=0.05)
    # the fail-safe holds the last valid demand 0.5 s, then ramps it: never full power
    hold = [w for t, w in demands if t_bad + 0.02 <= t < t_bad + 0.45]
    assert hold and all(w == pytest.approx(before[-1], abs=1.0) for w in hold)
    assert max(w for t, w in demands if t >= t_bad) <= before[-1] + 1.0
    assert PowerLeverMap().demand_W(0.2) > held_W + 40e3  # what flying it would have given
    # an observer (the web view) is shown the device's newest state as it came, flown or not:
    # the refused 0.2 m in the host's frames, and never in what the host flew (its recording)
    shown = [x for t, x in f.frames if t >= t_bad]
    assert shown and max(x for x in shown if x is not None) == pytest.approx(0.2)
    flown = [m.position_m for _, _, m in read_recording(f.rec) if isinstance(m, LeverState)]
    assert flown and max(flown) < 0.152


def test_a_hung_device_with_the_protocols_lease_is_lost_within_a_second(tmp_path):
    # SIGSTOP: no DELETE is sent; the token goes when the device's link lease runs out. The
    # example sets 500 ms (transport/link/tx/lease); Zenoh's default, 10 s, kept it 10 s.
    """Slow: a 16 s real-time flight with a real device process."""
    cmd = [sys.executable, str(EXAMPLE), "--duration", "60"]
    with Flight(tmp_path, cmd, max_time_s=16.0) as f:
        deadline = time.monotonic() + 60
        while f.first("device_info") is None or f.first("lever_link_up") is None:
            assert time.monotonic() < deadline, [e.kind for _, e in f.events]
            time.sleep(0.1)  # polling interval: until the device flies
        time.sleep(1.0)  # the scenario: a second of flight with the device before it hangs
        assert f.device is not None
        f.device.send_signal(signal.SIGSTOP)
        t_stop = time.monotonic()
        while f.first("device_token_lost") is None and time.monotonic() < t_stop + 5:
            time.sleep(0.02)  # polling interval: until the host loses the hung device
        f.device.send_signal(signal.SIGCONT)
        f.interrupt()  # what the test asserts has happened (or 5 s have passed)
        f.finish()
    lost = f.first("device_token_lost")
    assert lost is not None, [(round(t - t_stop, 3), e.kind) for t, e in f.events]
    # the lease (500 ms) plus the host's event path; 10 s with Zenoh's default lease
    assert lost[0] - t_stop < 1.5


def test_a_device_slower_than_its_info_says_is_flown_with_a_warning(tmp_path):
    # 50 Hz of states while its info claims 200 Hz: the host warns (+-20 %) and flies on
    """Slow: an 8 s real-time flight with a real device process."""
    cmd = [sys.executable, str(BAD), "--fault", "wrong_rate"]
    with Flight(tmp_path, cmd, max_time_s=8.0) as f:
        summary = f.finish()
    warned = f.first("device_rate")
    assert warned is not None, [e.kind for _, e in f.events]
    assert "its info says 200 Hz (allowed 160-240 Hz, +-20 %)" in warned[1].detail
    assert warned[1].value == pytest.approx(50, rel=0.2)
    assert summary["bus"]["link"]["state_rate_Hz"] == pytest.approx(50, rel=0.2)
    assert f.first("device_rate_ok") is None


def test_a_second_scene_sender_on_the_run_is_reported(tmp_path):
    # another process sends scenes too (a forgotten `cosim check-lever`, a controller started
    # before the host): the scenes' seq sequences interleave, and the host says so
    # the second sender starts once the device has flown a second (one sender until then), and
    # the run is ended once the host has said so (it used to start 4 s of wall time in and fly
    # a fixed 8 s to the end)
    """Slow: a real-time flight with a real device process, until the host's warning."""
    cmd = [sys.executable, str(EXAMPLE), "--duration", "60"]
    with Flight(tmp_path, cmd, max_time_s=120.0) as f:
        f.wait("a second flown with the device", lambda: f.flying_s(1.0))
        f.second_sender.set()
        f.wait("second_scene_sender", lambda: f.first("second_scene_sender"))
        f.interrupt()
        summary = f.finish()
    warned = f.first("second_scene_sender")
    assert warned is not None, [e.kind for _, e in f.events]
    assert "2 publishers on flightdeck/default/lever/scene" in warned[1].detail
    assert summary["bus"]["link"]["scene_senders_max"] == 2
    assert summary["bus"]["link"]["state_sources_max"] == 1
