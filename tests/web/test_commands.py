"""`cosim web` and `cosim replay` refuse bad input in one line with exit code 2, no traceback."""

import socket
import subprocess
import sys

import pytest


def cosim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cosim", *args], capture_output=True, text=True, timeout=60
    )


@pytest.mark.bus
def test_web_port_in_use_is_refused_rather_than_moved():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = cosim("web", "--port", str(port), "--duration", "1")
    assert r.returncode == 2
    assert f"127.0.0.1:{port}" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.process
def test_replay_of_a_file_that_is_not_a_recording(tmp_path):
    bad = tmp_path / "notes.mcap"
    bad.write_text("not an MCAP file\n" * 10)
    r = cosim("replay", str(bad), "--duration", "1")
    assert r.returncode == 2
    assert "notes.mcap" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.process
def test_bad_rate_and_speed():
    assert cosim("web", "--rate", "0", "--duration", "1").returncode == 2
    r = cosim("replay", "x.mcap", "--speed", "-1")
    assert r.returncode == 2 and "Traceback" not in r.stderr
