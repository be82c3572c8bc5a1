"""The README's real-lever recipe: `cosim run --lever external` and a device, nothing else.

The minimal example device (plain Python + zenoh, no project imports) connects to the host's
endpoint; the lever controller runs the cue logic only. Its states must reach the host, the
scenes must reach it, and its lever position must become the power demand (lever/mapping.py).
There is one scene sender and one state source on the run; a second `cosim lever` (the old
recipe's extra step) is refused.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cosim.bus import BusConfig, open_bus
from cosim.contracts.messages import LeverIntent, PowertrainState
from cosim.host.recording import read_recording
from lever.mapping import PowerLeverMap
from tests.conftest import free_port
from tests.cosim.busutil import LEVER_UP_S, START_S, wait_for
from tests.hardware import as_hardware

ROOT = Path(__file__).resolve().parents[2]
DEVICE = ROOT / "docs" / "examples" / "minimal_lever_device.py"

pytestmark = [pytest.mark.bus, pytest.mark.slow]


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def _until_listening(host: subprocess.Popen, port: int) -> None:
    """Until the host's Zenoh endpoint accepts connections; a host that exits first fails the
    test at once with its stderr (a fixed wait for the port hid that, and how long it took)."""
    if not wait_for(lambda: _listening(port) or host.poll() is not None, START_S):
        pytest.fail(f"the host did not listen on port {port} within {START_S:g} s")
    if not _listening(port):
        pytest.fail(f"the host exited ({host.returncode}) before listening: {host.stderr.read()}")


def test_minimal_device_flies_the_external_scenario(tmp_path):
    """Slow: a real-time host process and the example device process fly 14 simulated seconds."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    rec = tmp_path / "external.mcap"
    host = subprocess.Popen(
        [sys.executable, "-m", "cosim", "run", "--lever", "external", "--no-web", "--listen", endpoint,
         "--max-time", "14", "--record", str(rec), "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    device = second = None
    second_err = tmp_path / "second.err"
    try:
        # the device connects once the host listens (its Zenoh endpoint accepts connections)
        _until_listening(host, port)
        device = subprocess.Popen(  # a device: the CPU of its own (tests/hardware.py)
            as_hardware([sys.executable, str(DEVICE), "--connect", endpoint, "--duration", "40"]),
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        # a person's hand on the example device: its stand-in handle follows lever/intent
        target_m = 0.120
        with open_bus(BusConfig(connect=(endpoint,))) as bus:
            pub = bus.publisher(bus.keys.intent, LeverIntent)
            # the run's own lever controller is up (its token), so the second one meets it (a
            # fixed 4 s raced the first one's start on the loaded machine: its token came
            # 4.3 s after the host listened)
            first = bus.watch("lever")
            assert first.wait_alive(LEVER_UP_S), "the run's lever controller never came up"
            while host.poll() is None:
                if second is None:
                    # the old README's extra step: a second lever controller on the run, beside
                    # the hand (run to its end before the hand moved, a slow start of it left
                    # the hand still at 0 for most of the 14 s flight: 130 of 156 kW reached
                    # under a flake hunt's hogs)
                    with open(second_err, "w") as err_file:
                        second = subprocess.Popen(
                            [sys.executable, "-m", "cosim", "lever", "--mode", "realtime",
                             "--device", "external", "--connect", endpoint, "--duration", "5"],
                            stdout=subprocess.DEVNULL, stderr=err_file, text=True,
                        )  # fmt: skip
                pub.put(LeverIntent(position_m=target_m, source="test"))
                time.sleep(0.05)  # pacing: the hand's position at 20 Hz
        out, err = host.communicate(timeout=60)
        # refused at its start, or (not refused) ended by its --duration of 5 s: a hang guard
        assert second is not None
        second.wait(timeout=START_S)
    finally:
        for p in (host, device, second):
            if p is not None and p.poll() is None:
                p.terminate()
                p.wait(timeout=10)
    assert host.returncode == 0, err
    second_stderr = second_err.read_text()
    assert second.returncode == 2, second_stderr
    assert "another lever controller is on run 'default'" in second_stderr
    assert "Traceback" not in second_stderr
    summary = json.loads(out)
    link = summary["bus"]["link"]
    assert link["scene_senders_max"] == 1 and link["state_sources_max"] == 1
    assert link["device"] == "minimal-example minimal-0001" and link["positions_rejected"] == 0
    keys = summary["bus"]["messages"]["keys"]
    assert keys["flightdeck/default/lever/state"]["received"] > 500
    assert keys["flightdeck/default/lever/scene"]["received"] > 100
    # the only refusals: the test's hand intents (for the device) that the host does not fly
    # (issue 15: only the web's virtual lever, when the run enables it)
    intents = keys["flightdeck/default/lever/intent"]
    assert summary["bus"]["rejections"] == intents["rejected"]
    assert set(intents.get("reasons", {})) <= {"intent source 'test' is not the web's"}
    # the device's position became the demand: 120 mm of travel demands ~156 kW
    want_W = PowerLeverMap().demand_W(target_m)
    demands = [
        m.powerd_W
        for k, _, m in read_recording(rec)
        if isinstance(m, PowertrainState) and m.t_s > 8
    ]
    assert demands, "no powertrain states recorded"
    assert max(demands) == pytest.approx(want_W, rel=0.05)
