"""Shared test helpers: free loopback ports, so every test's Zenoh and viser servers get their own;
a hypothesis profile for every run; and the guard that keeps unmarked tests off the network.

A test that opens a Zenoh session or an IP socket must be marked `bus` (or `browser`, for
chromium); one that starts a local process without network (the CLI, ruff) `process`. The guard
fails a test at once, naming what it tried, when its markers do not allow it; so
`pytest -m "not bus and not browser"` opens no socket (and passes under `unshare -n`), and
`-m "not bus and not browser and not process"` starts no process either.
"""

from __future__ import annotations

import multiprocessing.process
import os
import random
import signal
import socket
import subprocess

import pytest
from hypothesis import settings

from tests import timing

# A child a test starts inherits this process's SIGINT disposition. A shell that starts
# `./test` in the background without job control (`nohup ./test &`, some CI runners) leaves
# SIGINT ignored, and every Python child then ignores Ctrl-C too: the tests that Ctrl-C an
# experiment or a recording's writer waited for an exit that never came (seen 2026-12-24).
# Python's own handler here is reset to the default in a child at exec, and a Python child
# then installs its KeyboardInterrupt as usual.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# One fixed profile for every run (CI and developers alike): no deadline (the machine is shared
# and loaded; speed is `cosim bench`'s), the failing example's reproduction blob printed, and no
# example database, so a run depends only on its seed. Without --hypothesis-seed a run draws one
# seed for every test, prints it in the header and again after a failure; a failure found so is
# then added to its test as an explicit @example (with a comment naming the seed).
settings.register_profile("flightdeck", deadline=None, print_blob=True, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "flightdeck"))


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--repeat",
        type=int,
        default=1,
        metavar="N",
        help="run every selected test N times, as [repK] (scripts/flake-hunt uses it)",
    )
    timing.addoption(parser)


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    n = metafunc.config.getoption("repeat")
    if n > 1:
        metafunc.fixturenames.append("_repeat")
        metafunc.parametrize("_repeat", range(n), ids=[f"rep{k}" for k in range(n)])


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """xdist (`./test` runs `--dist loadgroup`): the tests that share a module- or class-scoped
    fixture (a whole mission flown once, one browser, one Dask cluster) go to one worker, so
    the fixture is still built once; every other test goes wherever a worker is free. The
    browser tests make two groups and come last, in the order of `BROWSER_ORDER`.

    `parallel` (a bus test that judges no timing: `./test` runs it in phase 1, beside the
    socket-free tests) never goes
    with `browser`: chromium starved beside another test (docs/testing.md, "Phases")."""
    both = [
        i.nodeid
        for i in items
        if i.get_closest_marker("parallel") and i.get_closest_marker("browser")
    ]
    if both:
        raise pytest.UsageError(
            f"{both[0]}: marked both parallel and browser; browser tests run in phase 3, "
            "without phase 1 (docs/testing.md, Phases)"
        )
    outside = [
        i.nodeid
        for i in items
        if i.get_closest_marker("browser") and not i.nodeid.startswith(BROWSER_DIR)
    ]
    if outside:
        raise pytest.UsageError(
            f"{outside[0]}: a browser test outside {BROWSER_DIR}; ./test's phase 3 collects "
            f"only {BROWSER_DIR} (docs/testing.md, Phases): move it there"
        )
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        shared = any(
            d.scope in ("module", "class")
            for name in info.names_closure
            for d in info.name2fixturedefs.get(name, ())
        )
        if shared:
            item.add_marker(pytest.mark.xdist_group(_group(item)))
    items.sort(key=_browser_rank)  # stable: all else keeps its order


BROWSER_DIR = "tests/web/"
"""Where every browser test lives: `./test`'s phase 3 collects only this folder (2.5 s of CPU a
worker instead of 7 s for the whole suite, both workers at once at the phase's start); a
browser test elsewhere is refused at collection, in every phase, so none is left out unseen."""

BROWSER_ORDER = (
    "tests/web/test_browser_clock.py",
    "tests/web/test_tlx_browser.py",
    "tests/web/test_browser_replay.py",
    "tests/web/test_browser_summary.py",
    "tests/web/test_browser.py",
)
"""`./test`'s phase 3 runs the browser tests on 2 workers: the first file (its paused run and
the replay of its recording, ~55 s) on one, the others in this order on the other (~60 s), so
that the two runs which start a mission with a page open, the first file's and the last's,
do not start together. A group a file, xdist started those two together, and each took twice
as long (docs/testing.md, "Phases"). A browser file not listed goes last, with the others."""


def _group(item: pytest.Item) -> str:
    path = item.nodeid.split("::")[0]
    if item.get_closest_marker("browser") and path != BROWSER_ORDER[0]:
        return "browser-others"
    return path


def _browser_rank(item: pytest.Item) -> int:
    if not item.get_closest_marker("browser"):
        return 0
    path = item.nodeid.split("::")[0]
    return 1 + (BROWSER_ORDER.index(path) if path in BROWSER_ORDER else len(BROWSER_ORDER))


def pytest_collection_finish(session: pytest.Session) -> None:
    """Load (or compile) the lever's numba kernel once, before the first test, when a bus test
    is selected: a fresh checkout's first `cosim lever` compiles it (17 s on an idle machine,
    over the host's 60 s `LEVER_UP_S` under two CPU hogs at load 13: the first two of three
    real-time missions of a flake hunt "did not come up", 2026-12-24), and no test judges a
    compile. The kernel's cache (numba's, next to lever/kernel.py) is then warm for every
    process a test starts. In process, no socket: allowed everywhere."""
    if session.config.option.collectonly:
        return
    if any(item.get_closest_marker("bus") for item in session.items):
        from lever.node import NodeParams, warm_up

        warm_up(NodeParams())


def pytest_configure(config: pytest.Config) -> None:
    from hypothesis import core

    timing.configure(config)  # --times PATH (tests/timing.py)

    if config.getoption("hypothesis_seed", None) is None:
        # an xdist worker takes the seed its controller drew (one seed for the whole run)
        worker = getattr(config, "workerinput", None)
        seed = worker.get("flightdeck_seed") if worker else None
        core.global_force_seed = seed or random.SystemRandom().randrange(1, 2**31)


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node) -> None:
    """xdist: hand every worker the controller's seed."""
    node.workerinput["flightdeck_seed"] = _hypothesis_seed()


def _hypothesis_seed() -> object:
    from hypothesis import core

    return core.global_force_seed


def pytest_report_header(config: pytest.Config) -> str:
    return (
        f"hypothesis seed {_hypothesis_seed()} (repeat it: --hypothesis-seed={_hypothesis_seed()})"
    )


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    failed = terminalreporter.stats.get("failed", [])
    if any("hypothesis" in getattr(r, "keywords", {}) for r in failed):
        seed = _hypothesis_seed()
        terminalreporter.write_line(
            f"hypothesis: a property failed with --hypothesis-seed={seed}; rerun with it, then add "
            "the falsifying example to the test as an @example"
        )


_NET_FAMILIES = {socket.AF_INET, socket.AF_INET6}


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def port() -> int:
    return free_port()


class UnmarkedNetworkUse(AssertionError):
    """A test opened a socket, a Zenoh session or a process that its markers do not allow."""


def _allowed(item: pytest.Item) -> tuple[bool, bool]:
    """(network, processes) the item's markers allow: bus and browser both, process the second."""
    net = (
        item.get_closest_marker("bus") is not None or item.get_closest_marker("browser") is not None
    )
    return net, net or item.get_closest_marker("process") is not None


class _Guard:
    """Replaces the ways a test reaches the network or starts a process, for one test phase."""

    def __init__(self, where: str, network: bool, processes: bool) -> None:
        self.mp = pytest.MonkeyPatch()
        self.where = where
        self.network = network
        self.processes = processes

    def deny(self, what: str):
        where = self.where

        def refuse(*args, **kwargs):
            raise UnmarkedNetworkUse(
                f"{where} {what} but is not marked for it: mark it bus (Zenoh, sockets), "
                "browser or process (see tests/conftest.py)"
            )

        return refuse

    def __enter__(self) -> _Guard:
        mp = self.mp
        if not self.network:
            real_init = socket.socket.__init__
            deny_socket = self.deny

            def guarded_init(sock, family=-1, type=-1, proto=-1, fileno=None):
                fam = socket.AF_INET if family == -1 and fileno is None else family
                if fam in _NET_FAMILIES:
                    deny_socket(f"opened a socket ({socket.AddressFamily(fam).name})")()
                real_init(sock, family, type, proto, fileno)

            mp.setattr(socket.socket, "__init__", guarded_init)
            try:
                import zenoh
            except ImportError:  # pragma: no cover - zenoh is a runtime dependency
                pass
            else:
                mp.setattr(zenoh, "open", self.deny("opened a Zenoh session"))
        if not self.processes:
            mp.setattr(subprocess.Popen, "__init__", self.deny("started a process"))
            mp.setattr(multiprocessing.process.BaseProcess, "start", self.deny("started a process"))
            for name in ("fork", "forkpty", "posix_spawn", "posix_spawnp", "system"):
                if hasattr(os, name):
                    mp.setattr(os, name, self.deny(f"called os.{name}"))
        return self

    def __exit__(self, *exc) -> None:
        self.mp.undo()


def _guarded(item: pytest.Item):
    net, procs = _allowed(item)
    return _Guard(item.nodeid, net, procs)


# every phase of a test is guarded, so a module- or session-scoped fixture set up (or torn down)
# for a test is held to that test's markers too; `--times` measures each phase's CPU
@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item):
    with _guarded(item), timing.Phase(item):
        yield


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    with _guarded(item), timing.Phase(item):
        yield


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item, nextitem):
    with _guarded(item), timing.Phase(item):
        yield


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    timing.add_to_report(item, outcome.get_result())


# `./test` runs phase 1 while phases 2 and 3 run (docs/testing.md, "Phases"): each pytest
# writes at its end the last-failed list it read at its start, updated with its own results, so
# the one that ended last dropped the other's failures and `./test --lf` missed them. Each
# session now updates, under a lock, only its own tests' entries in the list on disk.
_REPORTED: set[str] = set()


def pytest_runtest_logreport(report) -> None:
    _REPORTED.add(report.nodeid)


def pytest_collectreport(report) -> None:
    _REPORTED.add(report.nodeid)


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_sessionfinish(session: pytest.Session):
    import fcntl

    config = session.config
    cache = getattr(config, "cache", None)
    if cache is None or hasattr(config, "workerinput"):  # -p no:cacheprovider, or a worker
        yield
        return
    key = "cache/lastfailed"
    try:
        lock = open(cache.mkdir("flightdeck") / "lastfailed.lock", "w")  # noqa: SIM115
    except OSError:  # a read-only cache directory: pytest warns of it itself
        yield
        return
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        others = cache.get(key, {})  # the list as the other sessions left it
        yield  # pytest's own plugin writes its list
        mine = cache.get(key, {})
        merged = {k: v for k, v in others.items() if k not in _REPORTED}
        merged.update({k: v for k, v in mine.items() if k in _REPORTED})
        if merged != mine:
            cache.set(key, merged)
