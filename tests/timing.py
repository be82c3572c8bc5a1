"""`--times PATH`: where the suite's time goes, per test and per file, wall and CPU.

For every test phase (setup, call, teardown) it records the wall time (pytest's own
`report.duration`) and the CPU time of the pytest process and of its finished children
(`resource.getrusage` of RUSAGE_SELF and RUSAGE_CHILDREN, user + system, before and after the
phase): a test that only waits has wall time and little CPU; one that computes, or starts
processes that compute, has both. A module- or session-scoped fixture is counted in the phase
of the test that set it up (or tore it down), so the per-file totals hold it. A child process
counts once it has been reaped (a process left running is counted when it is). Under xdist each
worker measures its own tests and the figures travel in the reports' `user_properties`.

At the end it prints the per-file table (slowest wall first) and writes every test's figures
to PATH as JSON, for `scripts/test-times` to compare two runs (`./test`'s later phases add their
tests to the first's file):

    .venv/bin/python -m pytest tests/cosim --times /tmp/after.json
    scripts/test-times /tmp/before.json /tmp/after.json
"""

from __future__ import annotations

import fcntl
import json
import os
import resource
import time
from collections import defaultdict
from pathlib import Path

import pytest

KEY = "cpu_s"


def addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--times",
        metavar="PATH",
        default=None,
        help="record wall and CPU time per test (self and reaped children), print them per "
        "file and write them to PATH as JSON (scripts/test-times compares two runs)",
    )


def cpu_s() -> float:
    """User + system CPU of this process and its reaped children, in seconds."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


class Phase:
    """The CPU used by one phase of a test, added to its report."""

    def __init__(self, item: pytest.Item) -> None:
        self.item = item
        self.on = bool(item.config.getoption("times", None))

    def __enter__(self) -> Phase:
        if self.on:
            self.t0 = cpu_s()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.on:
            self.item.stash[_cpu] = cpu_s() - self.t0


_cpu = pytest.StashKey[float]()


SLOW_S = 10.0
"""A test slower than this (setup, call and teardown) has a docstring saying why (issue 14)."""


def says_why_slow(item: pytest.Item) -> bool:
    """Whether the test's docstring, or its module's, says why it is slow ("Slow: ...")."""
    docs = (getattr(getattr(item, "function", None), "__doc__", None), item.module.__doc__)
    return any(d and "slow" in d.lower() for d in docs)


def add_to_report(item: pytest.Item, report: pytest.TestReport) -> None:
    used = item.stash.get(_cpu, None)
    if used is not None:
        report.user_properties.append((KEY, round(used, 3)))
        del item.stash[_cpu]
        if report.when == "call" and isinstance(item, pytest.Function):
            report.user_properties.append(("says_why_slow", says_why_slow(item)))


class Recorder:
    """Collects the phases' figures (on the controller, under xdist) and reports them."""

    def __init__(self, path: str) -> None:
        self.path = Path(path)
        self.tests: dict[str, dict[str, float]] = defaultdict(lambda: {"wall_s": 0.0, KEY: 0.0})
        self.t0 = time.monotonic()
        self.start_epoch_s = time.time()
        self.cpu0 = cpu_s()

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        t = self.tests[report.nodeid]
        t["wall_s"] += report.duration
        t[KEY] += sum(v for k, v in report.user_properties if k == KEY)
        for k, v in report.user_properties:
            if k == "says_why_slow":
                t[k] = v

    def per_file(self) -> list[tuple[str, int, float, float]]:
        files: dict[str, list[float]] = defaultdict(lambda: [0, 0.0, 0.0])
        for nodeid, t in self.tests.items():
            f = files[nodeid.split("::")[0]]
            f[0] += 1
            f[1] += t["wall_s"]
            f[2] += t[KEY]
        rows = [(name, int(n), w, c) for name, (n, w, c) in files.items()]
        return sorted(rows, key=lambda r: -r[2])

    def pytest_terminal_summary(self, terminalreporter) -> None:
        rows = self.per_file()
        wall = sum(r[2] for r in rows)
        cpu = sum(r[3] for r in rows)
        session_wall = time.monotonic() - self.t0
        w = terminalreporter.write_line
        w("")
        w(f"time per file (--times): {wall:.1f} s of tests, {cpu:.1f} s CPU (self + children)")
        w(f"{'file':<52} {'tests':>5} {'wall s':>8} {'share':>6} {'CPU s':>8} {'CPU/wall':>8}")
        for name, n, fw, fc in rows:
            share = fw / wall if wall else 0.0
            ratio = fc / fw if fw else 0.0
            w(f"{name:<52} {n:>5} {fw:>8.1f} {share:>6.1%} {fc:>8.1f} {ratio:>8.2f}")
        phase = os.environ.get("FLIGHTDECK_TIMES_PHASE")
        out = {
            "session_wall_s": round(session_wall, 1),
            "controller_cpu_s": round(cpu_s() - self.cpu0, 1),
            "start_epoch_s": self.start_epoch_s,
            "end_epoch_s": time.time(),
            "phases_wall_s": {phase or "all": round(session_wall, 1)},
            "tests": dict(self.tests),
        }
        # ./test's phases write one file, phase 1 at the same time as phase 2 (it runs in the
        # background): each merges what is there under a lock. Outside ./test, afresh.
        # Merged, the session's wall time is the span from the first start to the last end
        # (the phases overlap: their sum is more than the run took); the CPU times add up.
        with open(self.path, "a+") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            f.seek(0)
            text = f.read()
            if phase and text.strip():
                before = json.loads(text)
                out["controller_cpu_s"] = round(
                    out["controller_cpu_s"] + before["controller_cpu_s"], 1
                )
                if "start_epoch_s" in before:
                    out["start_epoch_s"] = min(out["start_epoch_s"], before["start_epoch_s"])
                    out["end_epoch_s"] = max(out["end_epoch_s"], before["end_epoch_s"])
                    out["phases_wall_s"] = {**before["phases_wall_s"], **out["phases_wall_s"]}
                    out["session_wall_s"] = round(out["end_epoch_s"] - out["start_epoch_s"], 1)
                out["tests"] = {**before["tests"], **out["tests"]}
            f.seek(0)
            f.truncate()
            f.write(json.dumps(out, indent=1))
        w(f"per-test figures written to {self.path}")
        quiet = [
            n
            for n, t in self.tests.items()
            if t["wall_s"] > SLOW_S and not t.get("says_why_slow", True)
        ]
        if quiet:
            w(f"over {SLOW_S:g} s with no docstring saying why it is slow ('Slow: ...'):")
            for n in quiet:
                w(f"  {self.tests[n]['wall_s']:6.1f} s  {n}")


def configure(config: pytest.Config) -> None:
    path = config.getoption("times", None)
    if path and not hasattr(config, "workerinput"):  # the controller (or a run without xdist)
        config.pluginmanager.register(Recorder(path), "flightdeck-times")
