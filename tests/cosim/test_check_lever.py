"""`cosim check-lever` passes protocol-conformant devices and fails faulty ones with the right reason.

Real processes on loopback: the checker listens on a free port, the device connects to it.
The faulty devices are the minimal example device with one deliberate fault each
(tests/cosim/bad_lever_device.py).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.conformance.rules import ALWAYS, RULES, CheckParams, bump_force_N
from lever import faults
from tests.hardware import as_hardware

pytestmark = pytest.mark.bus

ROOT = Path(__file__).resolve().parents[2]
BAD = Path(__file__).with_name("bad_lever_device.py")
EXAMPLE = ROOT / "docs" / "examples" / "minimal_lever_device.py"


def start(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stop(proc: subprocess.Popen) -> str:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
    return proc.stderr.read() if proc.stderr else ""


DEVICE_S = 120
"""How long a device runs (its --duration): longer than a check may take (its discovery
timeout of 60 s, its windows), so a check slowed by a loaded machine never sees its device end
(30 s did, at load 14); the test stops the device once the checker is done."""


def check(
    device_cmd: list[str] | None, port: int, *extra: str, hardware: bool = True
) -> tuple[int, dict]:
    """Run the checker (listening on `port`) against a device started with `device_cmd`.

    Both are processes of their own: the checker `cosim check-lever`, which asks for the
    real-time class while it checks (it stamps what it receives), the device as hardware
    (tests/hardware.py: the CPU a device has to itself); `hardware=False` for the project's own
    real-time programs, which ask for that class themselves, for their loops only. In pytest's process at nice 0 the
    checker lost a device's states beside the flake hunt's hogs ("633 of 995 states lost"). Its
    time is bounded by its own limits: discovery (`--timeout 60`) and at most three takes of a
    window; the run's deadline is a stuck checker's."""
    endpoint = f"tcp/127.0.0.1:{port}"
    cmd = [*device_cmd, "--duration", str(DEVICE_S), "--connect", endpoint] if device_cmd else []
    dev = start(as_hardware(cmd) if hardware else cmd) if cmd else None
    try:
        # a device process may take seconds to start on a loaded machine: wait up to 60 s
        # (`cosim lever` took over 30 s once, flake hunt at load ~15)
        args = ["check-lever", "--listen", endpoint, "--json", "--timeout", "60", *extra]
        r = subprocess.run(
            [sys.executable, "-m", "cosim", *args], capture_output=True, text=True, timeout=300
        )
    finally:
        err = stop(dev) if dev else ""
    assert "Traceback" not in err, err
    assert "Traceback" not in r.stderr, r.stderr
    assert r.stdout.strip(), (r.returncode, r.stderr)  # a checker that died says why
    return r.returncode, json.loads(r.stdout)


STREAM = ("state_decode", "state_sequence", "state_ranges", "idle_neutral")
"""The rules judged over the state stream of whatever windows ran (the idle window always),
but `state_rate`: the faults below leave the example's state loop alone, whose rate is judged
over the whole check (test_minimal_example_device_is_conformant) and, for a device that is
wrong in it, in test_wrong_rate_fails_state_rate; over the 1-2 s of a selection a rate says
less (a loaded machine's stall of the device is a larger part of it)."""


def rules(*names: str) -> tuple[str, str]:
    """`--rules` for a bad-device test: the rule its fault breaks and the stream's rules,
    which prove the device otherwise fine over the windows that ran (the whole check of the
    same device without its fault is test_minimal_example_device_is_conformant)."""
    return "--rules", ",".join([*names, *STREAM])


def by_name(report: dict) -> dict[str, dict]:
    return {c["name"]: c for c in report["checks"]}


def failed(report: dict) -> set[str]:
    return {c["name"] for c in report["checks"] if not c["passed"]}


def reasons(report: dict) -> dict[str, str]:
    """The failed rules with their reasons (a failing assertion's evidence)."""
    return {c["name"]: c["reason"] for c in report["checks"] if not c["passed"]}


@pytest.mark.parallel  # judges no timing: beside other tests in ./test (docs/testing.md)
def test_bump_reference_is_eq8_felt_at_the_handle():
    # Eq. 8: |F| peaks at F_b_max one width from the centre, 0 at the centre, and the climb
    # towards full power (x < p_b) is resisted (negative force at the handle).
    assert bump_force_N(0.075, 0.075, 0.004, 10.0) == 0.0
    assert bump_force_N(0.071, 0.075, 0.004, 10.0) == pytest.approx(-10.0)
    assert bump_force_N(0.079, 0.075, 0.004, 10.0) == pytest.approx(10.0)
    # 3 widths out: 5.5 % of the peak (the paper's figure, section 2.3.2)
    assert abs(bump_force_N(0.075 + 3 * 0.004, 0.075, 0.004, 10.0)) / 10.0 == pytest.approx(
        3 * math.exp(-4.0), rel=1e-12
    )


def test_minimal_example_device_is_conformant(port):
    """Slow: the whole check (~10 s of windows in real time) with a device and a checker process."""
    rc, report = check([sys.executable, str(EXAMPLE)], port)
    assert failed(report) == set(), reasons(report)
    assert rc == 0
    assert report["passed"] is True
    assert report["info"]["device_id"] == "minimal-0001"
    assert by_name(report)["state_rate"]["figures"]["rate_Hz"] == pytest.approx(200, rel=0.1)
    # docs/lever-protocol.md's table lists exactly the rules the checker runs, in order
    doc = (ROOT / "docs" / "lever-protocol.md").read_text()
    table = doc[doc.index("## 10. Conformance") : doc.index("## 11.")]
    assert re.findall(r"^\| `(\w+)` \|", table, flags=re.M) == [c["name"] for c in report["checks"]]
    assert [c["name"] for c in report["checks"]] == list(RULES)  # the --rules names
    assert report["selection"] is None


def test_a_selection_runs_its_rules_and_only_the_windows_they_need(port):
    # the fade without the ramp's steps: idle (1 s), the level settled and held (0.65 s), the
    # fade watched (0.5 s): about 2.2 s of states at 200 Hz, where the whole check has over 10
    cmd = [sys.executable, str(EXAMPLE)]
    rc, report = check(cmd, port, "--rules", "fade, state_sequence")
    assert rc == 0, reasons(report)
    assert [c["name"] for c in report["checks"]] == ["discovery", "info", "state_sequence", "fade"]
    assert report["selection"] == ["fade", "state_sequence"]
    p = CheckParams()
    planned_s = p.idle_s + p.settle_s + p.hold_s + p.watch_s
    n = int(re.match(r"(\d+) states", by_name(report)["state_sequence"]["reason"])[1])
    assert 0.5 * 200 * planned_s < n < 200 * (planned_s + 1.0), n


@pytest.mark.parallel  # judges no timing: beside other tests in ./test (docs/testing.md)
def test_an_unknown_rule_exits_2_naming_it():
    r = subprocess.run(
        [sys.executable, "-m", "cosim", "check-lever", "--rules", "fade,fad"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2
    assert "rules='fad'" in r.stderr and "one or more of discovery, info" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize(
    "cmd",
    [
        ["-m", "lever.protocol_device"],
        ["-m", "cosim", "lever", "--mode", "realtime", "--device", "sim"],
    ],
    ids=["protocol_device", "cosim_lever"],
)
def test_reference_sim_device_is_conformant(port, cmd):
    """Slow: the whole check (~10 s of windows in real time) with a device and a checker process."""
    # the simulated lever (SimLever, 10 kHz kernel) behind the protocol adapter, own process:
    # alone, and as `cosim lever` runs it (no host here, so its cue logic sends no scenes)
    rc, report = check([sys.executable, *cmd], port, hardware=False)
    assert failed(report) == set(), reasons(report)
    assert rc == 0
    assert report["info"]["kind"] == "sim"
    checks = by_name(report)
    assert checks["fade"]["figures"]["fade_s"] <= 0.1 + CheckParams().latency_margin_s
    # the sim device flags its watchdog and its limits in the fault bits
    assert checks["state_ranges"]["figures"]["faults_seen"] & faults.SCENE_TIMEOUT


def test_wrong_rate_fails_state_rate(port):
    cmd = [sys.executable, str(BAD), "--fault", "wrong_rate"]
    rc, report = check(cmd, port, *rules("state_rate"))
    assert rc == 1
    assert failed(report) == {"state_rate"}, reasons(report)
    reason = by_name(report)["state_rate"]["reason"]
    assert "info says 200 Hz" in reason
    assert by_name(report)["state_rate"]["figures"]["rate_Hz"] == pytest.approx(50, rel=0.2)


def test_out_of_range_position_fails_state_ranges(port):
    # The scene checks may fail too: a force checked at a (false) reported position, e.g. the
    # bump's Eq. 8, or the return force's onset, does not match what the device renders.
    allowed = {"state_ranges", "bump", "return_force"}
    cmd = [sys.executable, str(BAD), "--fault", "out_of_range"]
    rc, report = check(cmd, port, *rules("bump", "return_force"))
    assert rc == 1
    assert failed(report) <= allowed
    assert "state_ranges" in failed(report)
    reason = by_name(report)["state_ranges"]["reason"]
    assert "position_m=0.2100 outside [-0.002, 0.152] m (stroke 0.15 m +-2 mm)" in reason


def test_device_ignoring_scenes_fails_the_scene_checks(port):
    """Slow: the scene windows (~5 s in real time), with a device and a checker process."""
    # the invalid-scene, nonfinite and overflow windows left out: their rules pass for a
    # device that renders nothing (it is neutral whatever comes)
    cmd = [sys.executable, str(BAD), "--fault", "ignores_scene"]
    rc, report = check(cmd, port, *rules("return_force", "bump", "ramp", "fade"))
    assert rc == 1
    assert {"return_force", "bump", "ramp", "fade"} <= failed(report)
    assert "-10.00 N is expected" in by_name(report)["return_force"]["reason"]
    assert "inconclusive" in by_name(report)["fade"]["reason"]
    assert "inconclusive" in by_name(report)["ramp"]["reason"]
    assert {"state_sequence", "state_ranges", "info", "discovery"}.isdisjoint(failed(report))


INVALID = {"invalid_json", "invalid_schema", "invalid_range", "invalid_type"}


def test_device_that_does_not_fade_fails_fade_and_the_invalid_scene_rules(port):
    """Slow: most of the check's windows (~8 s in real time), with a device and a checker process."""
    # the bump, nonfinite and overflow windows left out
    cmd = [sys.executable, str(BAD), "--fault", "no_fade"]
    rc, report = check(cmd, port, *rules("fade", *INVALID, "return_force", "force_limit", "ramp"))
    assert rc == 1
    assert {"fade", *INVALID} <= failed(report)
    assert {"return_force", "force_limit", "info", "ramp"}.isdisjoint(failed(report))
    assert (
        "still rendering patterns 500 ms after the last scene" in by_name(report)["fade"]["reason"]
    )
    assert "kept force_ref_N at -10.00 N" in by_name(report)["invalid_json"]["reason"]


def check_exact(fault: str, port: int, rule: str, *others: str) -> dict:
    """A bad device fails exactly `rule`, judged (not inconclusive), in one run: the timing
    rules judge the device's own stamps, and the ramp rule steps until it has judged three.
    Run: `rule`, the stream's rules and `others` (`--rules`)."""
    cmd = [sys.executable, str(BAD), "--fault", fault]
    rc, report = check(cmd, port, *rules(rule, *others))
    assert [c["name"] for c in report["checks"]] == [
        n for n in RULES if n in {rule, *others, *STREAM, *ALWAYS}
    ]
    assert failed(report) == {rule}, reasons(report)
    assert "inconclusive" not in by_name(report)[rule]["reason"], report
    assert rc == 1
    return by_name(report)[rule]


def test_a_device_that_steps_its_force_fails_ramp(port):
    r = check_exact("steps", port, "ramp")
    assert "on a step of the scene from 0 to 20 N; allowed: at most 500 N/s (+25 %)" in r["reason"]
    # 20 N between two states: 4000 N/s when they are one 5 ms period apart, less when the
    # loaded machine made the device skip states at the step (1736 N/s seen: 11.5 ms); the
    # rule judges intervals up to 95 % of level / allowed, so a step shows above the allowed
    # rate whatever the spacing, and a ramp never does
    from cosim.conformance import musts

    assert r["figures"]["max_rate_N_s"] > musts.MAX_RAMP_N_S * (1 + musts.RAMP_TOLERANCE)


def test_a_fade_slower_than_100_ms_from_the_force_limit_fails_fade(port):
    # its fade is its 150 N/s ramp: 30 + 67 ms from 10 N (the old 10 N fade passed it), 163 ms
    # from the 20 N limit
    r = check_exact("slow_fade", port, "fade")
    assert r["reason"].startswith("from 20.0 N neutral only")
    assert "allowed 100 ms (+25 ms measurement margin)" in r["reason"]
    assert r["figures"]["fade_s"] > 0.14


def test_a_device_that_accepts_another_schema_fails_invalid_schema(port):
    r = check_exact("ignores_schema", port, "invalid_schema", *(INVALID - {"invalid_schema"}))
    assert "schema 2 (accepted: 1 only)" in r["reason"]
    assert "kept force_ref_N at -10.00 N" in r["reason"]


def test_a_device_without_a_fault_bit_on_a_nonfinite_sum_fails_nonfinite(port):
    r = check_exact("no_fault_bits", port, "nonfinite")
    assert "the force went to zero with no fault bit" in r["reason"]
    assert "motor_disabled (0x02)" in r["reason"] and "scene_timeout (0x20)" in r["reason"]


def test_a_device_that_crashes_on_an_overflowing_scene_fails_overflow(port):
    r = check_exact("crash_on_overflow", port, "overflow")
    assert "the device stopped publishing" in r["reason"]
    assert "accepted widths: [0.0001, 10] m" in r["reason"]


def test_info_in_another_schema_fails_info_with_the_reason(port):
    rc, report = check([sys.executable, str(BAD), "--fault", "bad_info"], port)
    assert rc == 1
    assert failed(report) == {"info"}
    assert "schema 2 not supported" in by_name(report)["info"]["reason"]
    assert report["info"] is None


@pytest.mark.parallel  # judges no timing: beside other tests in ./test (docs/testing.md)
def test_no_device_fails_discovery_with_the_key(port):
    rc, report = check(None, port, "--timeout", "1", "--no-rt")  # and the option parses
    assert rc == 1
    assert failed(report) == {"discovery"}
    assert "flightdeck/default/alive/device" in by_name(report)["discovery"]["reason"]


@pytest.mark.parallel  # judges no timing: beside other tests in ./test (docs/testing.md)
def test_bad_checker_option_exits_2_without_traceback():
    r = subprocess.run(
        [sys.executable, "-m", "cosim", "check-lever", "--timeout", "-1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2
    assert "discovery_timeout_s" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parallel  # judges no timing: beside other tests in ./test (docs/testing.md)
def test_params_reject_a_watch_shorter_than_timeout_plus_fade():
    with pytest.raises(ValueError, match="watch_s"):
        CheckParams(watch_s=0.15)


def test_a_second_scene_sender_on_the_run_fails_one_scene_sender(port):
    """Slow: the whole check (~10 s of windows in real time) with a device and a checker process."""
    # another process sends scenes while the checker runs (a forgotten `cosim run`)
    import threading

    from cosim.bus import BusConfig, open_bus
    from cosim.contracts.messages import HapticScene

    stop = threading.Event()

    def sender() -> None:
        with open_bus(BusConfig(connect=(f"tcp/127.0.0.1:{port}",))) as bus:
            pub = bus.publisher(bus.keys.scene, HapticScene)
            while not stop.wait(0.05):
                pub.put(HapticScene(cues=("other",)))

    t = threading.Thread(target=sender, daemon=True)
    t.start()
    try:
        rc, report = check([sys.executable, str(EXAMPLE)], port)
    finally:
        stop.set()
        t.join(5)
    assert rc == 1 and "one_scene_sender" in failed(report)
    r = by_name(report)["one_scene_sender"]
    assert "from another sender on flightdeck/default/lever/scene" in r["reason"]
    assert "allowed: 0" in r["reason"] and r["figures"]["foreign_scenes"] > 20


_SCOPE_PROBE = """
import contextlib, json, os, sys, threading, time
from cosim.bus import pacing
from cosim.cli import main

def classes():
    out = {}
    for tid in map(int, os.listdir("/proc/self/task")):
        with contextlib.suppress(OSError):  # a thread that ended meanwhile
            cls = os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority
            out[tid] = (*cls, os.getpriority(os.PRIO_PROCESS, tid))
    return out

port, how = sys.argv[1], sys.argv[2]
if how == "nice":  # a priority no kernel grants: the nice fallback
    pacing.RR_PRIORITY = pacing.RR_OTHERS_PRIORITY = 1000
argv = ["check-lever", "--listen", f"tcp/127.0.0.1:{port}", "--timeout", "1.5", "--json"]
argv += ["--no-rt"] if how == "no_rt" else []
before, seen, out = classes(), set(), {}
th = threading.Thread(target=lambda: out.setdefault("rc", main(argv)))
th.start()
while th.is_alive():  # the checker waits 1.5 s for a device that never comes
    for tid, cls in classes().items():
        seen.add((tid == th.native_id, *cls))
    time.sleep(0.02)  # polling interval
th.join()
print(json.dumps({"rc": out["rc"], "caller": before[threading.get_native_id()],
    "seen": sorted(seen), "changed": [[t, c, before.get(t)] for t, c in classes().items()
    if c != tuple(before.get(t, before[threading.get_native_id()]))]}))
"""


@pytest.mark.parallel  # judges no timing
@pytest.mark.parametrize("how", ["rt", "nice", "no_rt"])
def test_check_lever_puts_every_thread_back_and_no_rt_asks_nothing(port, how):
    """The checker called in a program (cosim.cli.main, in a thread of a fresh process) leaves
    every thread of it as it found it, Zenoh's included, whether it got the real-time class or
    (a priority refused) the nice fallback; with --no-rt no thread leaves its class meanwhile."""
    r = subprocess.run(
        [sys.executable, "-c", _SCOPE_PROBE, str(port), how],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["rc"] == 1  # no device: the check fails at discovery, as it should
    caller = tuple(out["caller"])
    checker = {tuple(c[1:]) for c in out["seen"] if c[0]}
    if how == "no_rt":
        assert {tuple(c[1:]) for c in out["seen"]} == {caller}  # every thread, all along
    elif how == "nice":
        if checker == {caller}:
            pytest.skip("a lower nice value is refused here too: nothing to put back")
        assert (caller[0], caller[1], -5) in checker, checker  # raise_priority(niceness=-5)
    elif (os.SCHED_RR, 10, caller[2]) not in checker:
        pytest.skip(f"SCHED_RR not allowed here: the checker ran as {checker}")
    assert out["changed"] == []  # every thread back where it was, those started meanwhile too
