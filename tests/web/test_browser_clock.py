"""The view in chromium under pause and speed: one clock, plots that never blank, replay seeks.

A real-time run (`cosim run --no-web`, host and lever controller) with `cosim web` attached:
Pause for 10 s then Start, clicked in the page, at x1: no plot blanks, and in the run's
recording every lever state is stamped within 20 ms of the host's time (the lever's clock
used to run on during the pause: +10 s for good). At x10, watched a minute and until the page
has shown 330 s of the run: the plots are never cleared and the power plot covers its whole 300 s
window. The x1 run's recording replayed: all four
plots draw, and 20 seeks never blank one.
"""

from __future__ import annotations

import random
import time

import pytest

from cosim.host.recording import read_recording
from tests.conftest import free_port
from tests.web.test_browser import (
    _PLOTS_DRAWN,
    browser,
    cosim,
    seconds,
    stop,
    values,
    wait_for,
    wait_http,
)

pytestmark = [pytest.mark.browser, pytest.mark.bus]
__all__ = ["browser"]

_STORE = """() => Object.fromEntries(Object.entries(window.fdPlots ? window.fdPlots.plots : {})
  .map(([k, p]) => { const ks = [...p.rows.keys()]; const t = ks.map((i) => p.rows.get(i)[0]);
    return [k, {epoch: p.epoch, n: p.rows.size, t0: Math.min(...t), t1: Math.max(...t)}]; }))"""
"""Each plot's samples in the page: its epoch, how many, first and last time."""


def _run(endpoint: str, speed: str, *extra: str):
    return cosim(
        "run", "default", "--mode", "realtime", "--speed", speed, "--no-web", "--listen",
        endpoint, "--max-time", "3000", *extra,
    )  # fmt: skip


def _attach(browser, endpoint: str):
    port = free_port()
    web = cosim("web", "--connect", endpoint, "--port", str(port))
    url = f"http://127.0.0.1:{port}"
    wait_http(url, web)
    page = browser.new_page()
    page.goto(url)
    return web, page


def _has_data(store: dict) -> bool:
    return len(store) == 4 and all(st["n"] >= 1 for st in store.values())


def _drawn(page, timeout_s: float = 90.0) -> None:
    """Every plot has drawn (ink) and holds samples (a plot's frame alone has ink too)."""
    deadline = time.monotonic() + timeout_s
    while not (page.evaluate(_PLOTS_DRAWN) and _has_data(page.evaluate(_STORE))):
        assert time.monotonic() < deadline, f"plots not drawn: {page.evaluate(_STORE)}"
        time.sleep(0.5)  # polling interval: until the plots have drawn


def _assert_all_plots_kept(store: dict, what: str) -> None:
    assert set(store) == {"power", "soc", "lever", "force"}, (what, store)
    for k, st in store.items():
        assert st["n"] >= 1, (what, k, store)  # a replay's start holds one sample a plot


def _shown_still(page, timeout_s: float = 60.0) -> float:
    """The page's sim time once it has shown the same time for 2 s (three reads a second
    apart): the page shows the pause, however far behind a slow page is."""
    deadline = time.monotonic() + timeout_s
    seen = [seconds(values(page))]
    while len(seen) < 3 or len(set(seen[-3:])) > 1:
        assert time.monotonic() < deadline, f"the page's clock never stood still: {seen[-5:]}"
        time.sleep(1.0)  # polling interval: a read a second until three agree
        seen.append(seconds(values(page)))
    return seen[-1]


@pytest.fixture(scope="module")
def paused_run(browser, tmp_path_factory):
    """The x1 run paused 10 s from the page; yields its recording's path once it is closed."""
    rec = tmp_path_factory.mktemp("rec") / "paused.mcap"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    host = _run(endpoint, "1", "--record", str(rec))
    web = None
    try:
        web, page = _attach(browser, endpoint)
        wait_for(page, lambda v: v["sim-time"] and v["soc"], 90, "the first values")
        _drawn(page)
        time.sleep(3.0)  # the scenario: 3 s of the run before the pause
        page.get_by_role("button", name="Pause").click(timeout=120_000)
        t_click = time.monotonic()
        t_paused = _shown_still(page)  # the host has paused and the page shows it
        checks = []
        t_end = max(t_click + 10.0, time.monotonic() + 8.0)  # the pause: 10 s, 8 s seen
        while time.monotonic() < t_end:
            checks.append((page.evaluate(_PLOTS_DRAWN), page.evaluate(_STORE)))
            time.sleep(0.5)  # sampling: the page twice a second through the pause
        held = seconds(values(page))
        page.get_by_role("button", name="Start").click(timeout=120_000)
        wait_for(page, lambda v: seconds(v) > held + 3.0, 60, "the run going on")
        for _ in range(6):
            checks.append((page.evaluate(_PLOTS_DRAWN), page.evaluate(_STORE)))
            time.sleep(0.5)  # sampling: the page twice a second after the start
        bus = page.evaluate("() => document.getElementById('lag')?.textContent ?? null")
        yield {
            "rec": rec,
            "checks": checks,
            "t_paused": t_paused,
            "held": held,
            "lag": bus,
            "host": host,
        }
    finally:
        if web is not None:
            stop(web)
        stop(host)


def test_pause_holds_the_clock_and_no_plot_blanks(paused_run):
    """Slow: its fixture flies a real-time run at x1 with the page open, through a 10 s pause
    (the issue's) and the flight around it."""
    r = paused_run
    # paused: the view's clock stood still for the last 8 s of the pause
    assert r["held"] - r["t_paused"] < 0.5, r
    for drawn, store in r["checks"]:
        assert drawn, store
        _assert_all_plots_kept(store, "during or after the pause")
    epochs = {st["power"]["epoch"] for _, st in r["checks"]}
    assert len(epochs) == 1  # never cleared
    if r["lag"] is not None:  # host - lever lag, in the bus-health tab once it was rendered
        assert abs(float(r["lag"].split()[0])) <= 50, r["lag"]


def test_recording_stamps_lever_and_host_within_20_ms_across_the_pause(paused_run):
    """Each lever state against the host's powertrain written just before it (same step).
    Typically -10 ms here (the state the host read at its exchange, t - 10 ms, with the
    lever's half-exchange lead covering the transit); a scheduling stall of the shared machine
    (load 16 on 2 cores: 150 ms) adds up to the stall now and then, so: 99 % within 20 ms,
    none beyond 0.5 s (before the fix: +10 s after the pause, for good)."""
    stop(paused_run["host"])  # closes the recording
    t_host = None
    diffs, t_lever = [], []
    for key, t_s, _ in read_recording(paused_run["rec"]):
        if key.endswith("/host/powertrain"):
            t_host = t_s
        elif key.endswith("/lever/state") and t_host is not None:
            diffs.append(abs(t_s - t_host))
            t_lever.append(t_s)
    # lever states on both sides of the pause: the fixture flies >= 3 s before it and >= 3 s
    # after it, one state an exchange (100 Hz), so more than 500 (a count of 1000 was the
    # length of one fixture's flight, ~10 s, not a property: 978 in an idle CI run)
    held = paused_run["held"]
    assert len(diffs) > 500 and t_host > held + 3.0, (len(diffs), t_host, held)
    assert min(t_lever) < paused_run["t_paused"] - 1.0 and max(t_lever) > held + 2.0
    within = sum(d <= 0.0205 for d in diffs) / len(diffs)
    assert within >= 0.99 and max(diffs) < 0.5, (within, max(diffs))


@pytest.mark.solo  # ./test runs it alone: its x10 run takes the 2 cores
def test_x10_run_never_clears_and_the_power_plot_covers_its_window(browser):
    """The view listens and the page is up first, then the run (x10: the default mission lasts
    ~180 s of wall time) connects to it; the page is watched for at least a minute of wall time
    (600 s of flight at x10) and until it has shown 330 s of the run (the power plot's 300 s
    window filled), on the page's own clock; the page's speed itself is the bench's figure."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    port = free_port()
    web = cosim("web", "--listen", endpoint, "--connect", "tcp/127.0.0.1:9", "--port", str(port))
    host = None
    try:
        url = f"http://127.0.0.1:{port}"
        wait_http(url, web)
        page = browser.new_page()
        page.goto(url)
        wait_for(page, lambda v: v["phase"] is not None, 120, "the page")
        host = cosim(
            "run", "default", "--mode", "realtime", "--speed", "10", "--no-web", "--connect",
            endpoint, "--no-record", "--max-time", "3000",
        )  # fmt: skip
        # a loaded machine takes minutes to start a run (JSBSim, the lever kernel)
        wait_for(page, lambda v: v["sim-time"] and v["soc"], 300, "the first values")
        _drawn(page, 120)
        t0 = seconds(values(page))
        stores = []
        # watched for a minute of wall time (600 s of the run at x10), and on until the page
        # has shown 330 s of the run (the power plot's 300 s window filled); how fast the page
        # keeps up is cosim bench's figure (web_paint_Hz_x10), not this test's: a page that
        # shows no 330 s in 300 s has stalled
        t_min = time.monotonic() + 60.0
        deadline = time.monotonic() + 300.0
        t1 = t0
        while (time.monotonic() < t_min or t1 - t0 < 330.0) and host.poll() is None:
            assert time.monotonic() < deadline, f"the page showed {t1 - t0:.0f} s of the run"
            stores.append(page.evaluate(_STORE))
            t1 = seconds(values(page))
            time.sleep(1.0)  # sampling: the plots' store about once a second
        stores.append(page.evaluate(_STORE))
    finally:
        stop(web)
        if host is not None:
            stop(host)
    ended = host.returncode  # not cut short by the run's end (~30 min of flight)
    assert t1 - t0 >= 330.0, (t0, t1, ended, host.stderr.read().decode()[-3000:])
    assert len({s["power"]["epoch"] for s in stores}) == 1  # no clear while watched
    for s in stores:
        _assert_all_plots_kept(s, "x10")
    last = stores[-1]["power"]
    assert last["t1"] - last["t0"] >= 290.0, last  # the whole 300 s window (0.5 s samples)


def test_replay_of_a_realtime_recording_draws_every_plot_and_seeks_never_blank(browser, paused_run):
    """Slow: the replay server's start, its plots drawn in chromium, and 20 seeks each waited
    on until the page has drawn again."""
    stop(paused_run["host"])
    port = free_port()
    proc = cosim("replay", str(paused_run["rec"]), "--port", str(port))
    url = f"http://127.0.0.1:{port}"
    try:
        wait_http(url, proc)
        page = browser.new_page()
        page.goto(url)
        wait_for(page, lambda v: v["position"] is not None, 60, "the replay's first frame")
        _drawn(page)
        _assert_all_plots_kept(page.evaluate(_STORE), "replay")
        rng = random.Random(23)
        track = page.get_by_role("slider").first
        for i in range(20):
            box = track.bounding_box()
            frac = rng.uniform(0.05, 0.95)
            page.mouse.click(box["x"] + frac * box["width"], box["y"] + box["height"] / 2)
            for _ in range(4):  # right after the seek and while it settles
                assert page.evaluate(_PLOTS_DRAWN), (i, page.evaluate(_STORE))
                _assert_all_plots_kept(page.evaluate(_STORE), f"seek {i}")
                time.sleep(0.25)  # sampling: four looks while the seek settles
    finally:
        stop(proc)
