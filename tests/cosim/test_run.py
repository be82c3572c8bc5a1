"""`cosim run`: real time is the default, it prints the web view's URL and the view answers; --json and bad options."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import urllib.request

import pytest

from cosim.cli import main
from tests.conftest import free_port


@pytest.mark.bus
@pytest.mark.slow
def test_run_realtime_is_the_default_and_prints_json(capsys):
    """Slow: 20 simulated seconds in real time at 10x, with its lever process."""
    code = main(
        ["run", "short", "--speed", "10", "--no-web", "--no-record", "--json", "--max-time", "20"]
    )
    assert code == 0
    s = json.loads(capsys.readouterr().out)
    assert s["sim_time_s"] == pytest.approx(20.0)
    assert s["bus"]["link"]["mode"] == "realtime"
    # (a machine too busy to keep 10x can lose the lever for a moment: counted, not asserted)
    assert isinstance(s["bus"]["peer_losses"], int) and s["recording"] is None


@pytest.mark.bus
def test_a_well_known_port_taken_at_the_last_moment_falls_back_to_a_free_one(monkeypatch):
    """Two real-time runs started at once both find 7447 free and one binds it first: the
    other listens on a free port instead of failing (a flake hunt's two runs at once: one
    failed with "Address already in use"). The well-known port is replaced here by one this
    test holds, and the look before the bind says it is free."""
    import socket

    from cosim.host import control, processes

    held = socket.socket()
    held.bind(("127.0.0.1", 0))
    held.listen()
    port = held.getsockname()[1]
    monkeypatch.setattr(control, "DEFAULT_PORT", port)
    monkeypatch.setattr(processes, "port_free", lambda p: True)
    try:
        bus, endpoint = control.open_host_bus("fb", "realtime", processes.BusOptions())
        bus.close()
    finally:
        held.close()
    assert endpoint.startswith("tcp/127.0.0.1:") and endpoint != f"tcp/127.0.0.1:{port}"


@pytest.mark.bus
@pytest.mark.slow
def test_run_starts_the_web_view_and_prints_its_url(tmp_path):
    """Slow: a `cosim run` process with its lever process and web view, until the view answers."""
    port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cosim",
            "run",
            "short",
            "--speed",
            "5",
            "--max-time",
            "60",
            "--web-port",
            str(port),
            "--record",
            str(tmp_path / "r.mcap"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = None
        # generous: on the loaded 2-core machine the run, its lever process and the view took
        # over 90 s to come up (issue 14)
        deadline = time.monotonic() + 300
        while url is None and time.monotonic() < deadline:
            line = proc.stderr.readline()
            if not line:
                break
            if "web view at " in line:
                url = line.split("web view at ", 1)[1].strip()
        assert url == f"http://127.0.0.1:{port}"
        body = b""
        while time.monotonic() < deadline and not body:
            try:
                with urllib.request.urlopen(url, timeout=2) as r:
                    body = r.read()
            except OSError:
                time.sleep(0.5)  # polling interval: until the view's server answers
        assert b"<html" in body.lower() or b"<!doctype" in body.lower()
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130  # SIGTERM: stopped cleanly, recording closed
    assert (tmp_path / "r.mcap").stat().st_size > 0


BUS = pytest.mark.bus


@pytest.mark.parametrize(
    ("args", "what"),
    [
        (["--speed", "0"], "--speed"),
        (["--max-time", "-1"], "--max-time"),
        (["--mode", "in-process", "--record", "/proc/nope/x.mcap", "--max-time", "1"], "recording"),
        # the bus modes look for a free loopback port before they read the bus options
        pytest.param(
            ["--mode", "lockstep", "--no-record", "--connect", "nowhere"], "nowhere", marks=BUS
        ),
        pytest.param(["--mode", "lockstep", "--no-record", "--lease", "1"], "lease", marks=BUS),
        pytest.param(
            ["--mode", "lockstep", "--no-record", "--config", "/nope.json5"],
            "/nope.json5",
            marks=BUS,
        ),
    ],
)
def test_bad_options_exit_2(capsys, args, what):
    assert main(["run", "short", "--no-web", "--json", *args]) == 2
    assert what in capsys.readouterr().err


def test_unknown_scenario_names_the_built_ins(capsys):
    assert main(["run", "nosuch", "--no-web"]) == 2
    err = capsys.readouterr().err
    assert "nosuch" in err and "default" in err and "short" in err


@pytest.mark.bus
@pytest.mark.slow
def test_the_host_joins_a_router_with_connect_and_lease():
    """`cosim run --connect` (a router, as a lab network would use) and `--lease`: a client
    of the router, never linked to the host directly, sees the run's aircraft states.

    Slow: a router, `cosim run` and a client, real processes in real time."""
    from cosim import bus
    from cosim.contracts.messages import AircraftState

    router_ep = f"tcp/127.0.0.1:{free_port()}"
    with (
        bus.open_bus(bus.BusConfig(mode="router", listen=(router_ep,))),
        bus.open_bus(bus.BusConfig(mode="client", connect=(router_ep,))) as obs,
    ):
        seen = obs.queue(obs.keys.aircraft, AircraftState, 4096)
        out = subprocess.run(
            [
                sys.executable, "-m", "cosim", "run", "short", "--mode", "lockstep",
                "--no-record", "--no-web", "--json", "--max-time", "20", "--connect", router_ep,
                "--lease", "800",
            ],
            capture_output=True,
            timeout=240,
        )  # fmt: skip
        assert out.returncode == 0, out.stderr.decode()
        summary = json.loads(out.stdout.decode().strip().splitlines()[-1])
        assert summary["sim_time_s"] == pytest.approx(20.0)
        assert summary["bus"]["peer_losses"] == 0
        # 30 Hz over 20 s of simulated time, less the few before the subscription matched
        n = 0
        while seen.get(0.5) is not None:
            n += 1
        assert 500 <= n <= 601, n


@pytest.mark.bus
@pytest.mark.slow
def test_run_keeps_its_keys_under_its_run_id(capsys):
    """Slow: 5 simulated seconds in real time at 10x, with its lever process."""
    # --run: two runs can share a network; the host, its lever controller and the device
    # (here the simulated one, behind the protocol) all use flightdeck/<ID>/
    code = main(
        ["run", "short", "--run", "lab2", "--speed", "10", "--no-web", "--no-record", "--json",
         "--max-time", "5", "--listen", f"tcp/127.0.0.1:{free_port()}"]
    )  # fmt: skip
    assert code == 0
    s = json.loads(capsys.readouterr().out)
    keys = s["bus"]["messages"]["keys"]
    assert keys and all(k.startswith("flightdeck/lab2/") for k in keys)
    assert keys["flightdeck/lab2/lever/state"]["received"] > 100
    assert s["bus"]["link"]["device"] is not None  # the device answered its info on lab2


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--run", "a b"], "--run 'a b': must be 1-64 of [A-Za-z0-9_-]"),
        (["external", "--lever", "sim"], "--lever sim: scenario <built-in external>"),
        (["--lever", "external", "--mode", "lockstep"], "runs in real time only"),
    ],
)
@pytest.mark.process
def test_bad_lever_and_run_options_exit_2_with_one_line(argv, message):
    r = subprocess.run(
        [sys.executable, "-m", "cosim", "run", *argv, "--no-web", "--no-record"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    assert message in r.stderr and "Traceback" not in r.stderr


@pytest.mark.process
def test_help_lists_the_built_in_scenarios_and_the_real_lever_recipe():
    r = subprocess.run(
        [sys.executable, "-m", "cosim", "run", "--help"], capture_output=True, text=True, timeout=60
    )
    text = " ".join(r.stdout.split())
    assert r.returncode == 0
    assert "built-in name (default, external, fly, short)" in text
    assert "`cosim run --lever external`" in text and "--run ID" in text
