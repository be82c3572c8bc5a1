"""The browser view in headless Debian chromium against a real-time `cosim run`.

A real-time run of the default mission (`cosim run --no-web`: host and lever controller) with
`cosim web` attached to it, all real processes on loopback ports, is watched from two tabs:
the page loads, values update, the virtual lever changes the power demand, a failure click
reaches the host and comes back in the powertrain state. The README's screenshot
(docs/screenshot.png) is taken here. Helpers are shared with test_browser_replay.py.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import pytest

from lever.mapping import PowerLeverMap
from tests.conftest import free_port

pytestmark = [pytest.mark.browser, pytest.mark.bus]

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ROOT = Path(__file__).resolve().parents[2]
SCREENSHOT = ROOT / "docs" / "screenshot.png"
_PLOTS_DRAWN = """() => {
  const canvases = [...document.querySelectorAll('.fd-plot canvas')];
  if (canvases.length === 0) return false;
  return canvases.every((c) => {
    const g = c.getContext('2d');
    if (!g || c.width === 0 || c.height === 0) return false;
    const d = g.getImageData(0, 0, c.width, c.height).data;
    let ink = 0;
    for (let i = 3; i < d.length; i += 64) if (d[i] > 0) ink++;
    return ink > 50;
  });
}"""
"""True when every plot canvas on the page has drawn something (its axes, its lines)."""
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
IDS = [
    "sim-time",
    "phase",
    "altitude",
    "position",
    "flow-case",
    "soc",
    "powerd",
    "failures",
    "intent",
    "lever-pos",
]


def cosim(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "cosim", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=kw.pop("cwd", None),
        start_new_session=True,
        **kw,
    )


def stop(proc: subprocess.Popen) -> None:
    """SIGINT (the run closes its recording and stops its children), then SIGKILL the group."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


def wait_http(url: str, proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"process ended early: {proc.stderr.read().decode()[-2000:]}")
        try:
            urllib.request.urlopen(url, timeout=1.0).read(100)
            return
        except OSError:
            time.sleep(0.3)  # polling interval: until the server answers
    raise AssertionError(f"{url} did not answer in {timeout_s} s")


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.skip("Debian's chromium is not installed (./test installs it when run as root)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw, tempfile.TemporaryDirectory() as profile:
        ctx = pw.chromium.launch_persistent_context(
            profile,
            executable_path=CHROMIUM,
            headless=True,
            args=FLAGS,
            viewport={"width": 1280, "height": 800},
        )
        yield ctx
        ctx.close()


def values(page) -> dict[str, str | None]:
    """The panel figures, read in one go (the panels are re-rendered at the view rate)."""
    return page.evaluate(
        "ids => Object.fromEntries(ids.map(i => [i, document.getElementById(i)?.textContent ?? null]))",
        IDS,
    )


def wait_for(page, pred, timeout_s: float = 20.0, what: str = "") -> dict:
    deadline = time.monotonic() + timeout_s
    v = values(page)
    while time.monotonic() < deadline:
        v = values(page)
        if pred(v):
            return v
        time.sleep(0.2)  # polling interval of this wait
    raise AssertionError(f"timed out waiting for {what}: last values {v}")


def seconds(v: dict) -> float:
    return float(v["sim-time"].split()[0])


def kw(v: dict, key: str) -> float:
    return float(v[key].split()[0])


@pytest.fixture(scope="module")
def live(browser):
    """A real-time run of the default mission (x4, `cosim run --no-web --web-lever`: host and lever
    controller) and `cosim web` attached to it as a process of its own, watched from two tabs."""
    bus_port, port = free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{bus_port}"
    host = cosim(
        "run", "default", "--mode", "realtime", "--speed", "4", "--no-web", "--web-lever", "--listen",
        endpoint, "--no-record", "--max-time", "3000",
    )  # fmt: skip
    web = cosim("web", "--connect", endpoint, "--port", str(port))
    url = f"http://127.0.0.1:{port}"
    try:
        wait_http(url, web)
        # the second tab is small: software WebGL renders every tab on these two cores
        pages = [browser.new_page(), browser.new_page()]
        pages[1].set_viewport_size({"width": 900, "height": 560})  # above the mobile layout
        for p in pages:
            p.goto(url)
        yield url, pages, host
    finally:
        stop(web)
        stop(host)
        err = web.stderr.read().decode()
        assert "Traceback" not in err, err[-2000:]


def test_page_loads_and_values_update_in_two_tabs(live):
    """Slow: the first test on the module's live run: it waits for the run to start and both
    tabs to show its first values (7 s idle; 32 s under another engineer's benchmark)."""
    url, pages, _ = live
    first = [
        wait_for(p, lambda v: v["sim-time"] and v["soc"], 60, "the first values") for p in pages
    ]
    for p, f in zip(pages, first, strict=True):
        p.bring_to_front()  # chromium throttles a background tab's frames (and viser's sends)
        v = wait_for(p, lambda v, f=f: seconds(v) > seconds(f) + 1.0, 60, "time to advance")
        assert v["phase"] in {"takeoff", "climb", "cruise", "descent", "approach"}
        assert 0.0 < kw(v, "soc") <= 100.0
        assert v["flow-case"] in {"a", "b", "c", "d", "e", "f", "-"}
    page = pages[0]
    # the scene is there: viser's canvas, and the panel title of the run
    assert page.locator("canvas").count() >= 1
    assert page.get_by_text("flightdeck-cosim: run").count() >= 1
    # no GPU here (chromium's WebGL in software): the 3D view runs light, and the page says so
    page.wait_for_function("() => window.fdView3d && window.fdView3d.mode !== 'pending'")
    v3 = page.evaluate("() => window.fdView3d")
    assert v3["software"] and v3["mode"] == "light" and v3["rate_Hz"] == 4, v3
    assert "3D view reduced" in page.locator("#fd-3d-note").text_content()
    # both tabs said so (web/view3d.js clicks web/tabs.py LIGHT_BUTTON), and the server sends
    # the scene at the light rate; a tab in full 3D (?full3d, as with a GPU) puts it back to
    # the full rate while it is open: the ablation
    for p in pages:
        p.wait_for_function("() => window.fdView3d && window.fdView3d.told !== null")
    _scene_rate(page, "8 Hz")
    full = pages[0].context.new_page()
    full.set_viewport_size({"width": 900, "height": 560})  # small: software WebGL in full
    try:
        full.goto(url + "?full3d")
        full.wait_for_function("() => window.fdView3d && window.fdView3d.mode === 'full'")
        _scene_rate(page, "25 Hz")
        assert full.evaluate("() => window.fdView3d.told") is None
    finally:
        full.close()
    _scene_rate(page, "8 Hz")
    page.get_by_role("tab", name="Plots").click()  # as it was (the README's screenshot)


def _scene_rate(page, want: str) -> None:
    """Wait until the bus panel says the 3D scene is sent at `want` (the panel: 5 Hz; its tab is
    opened first: an inactive tab's panel is not in the page)."""
    page.get_by_role("tab", name="Bus health").click()
    page.wait_for_function(
        "w => document.getElementById('scene-rate')?.textContent === w", arg=want, timeout=30_000
    )


def test_virtual_lever_changes_the_power_demand(live):
    _, pages, _ = live
    page = pages[0]
    page.bring_to_front()  # chromium throttles a background tab's frames (and viser's sends)
    lm = PowerLeverMap()
    full = lm.demand_W(lm.stroke_m) / 1e3
    slider = page.locator(".mantine-Slider-root").first

    def slide(fraction: float) -> None:
        """Click the slider's track until the view shows the web intent there (a click can be
        lost while software WebGL keeps the page's main thread busy)."""
        want = fraction * 1e3 * lm.stroke_m
        last = None
        for i in range(6):
            # a slightly different point each time, so that a retry is a new value for the slider
            # (a click on the value it already has sends nothing)
            f = min(max(fraction + (-0.004 * i if fraction > 0.5 else 0.004 * i), 0.0), 1.0)
            # where the track is now: panels above it grow as the run's values arrive
            slider.scroll_into_view_if_needed()
            track = slider.bounding_box()
            page.mouse.click(track["x"] + f * track["width"], track["y"] + track["height"] / 2)
            try:
                wait_for(
                    page,
                    lambda v: (
                        (v["intent"] or "").endswith("(web)") and abs(kw(v, "intent") - want) < 10.0
                    ),
                    timeout_s=6.0,
                    what="the web intent",
                )
                return
            except AssertionError as exc:
                last = exc
        raise AssertionError(f"the slider never set the intent to {want:.0f} mm: {last}")

    slide(0.99)  # near the forward stop: the first web intent takes the lever from the pilot
    # the return-force wall beyond powera may push the hand back short of the stop
    v = wait_for(
        page,
        lambda v: (v["intent"] or "").endswith("(web)") and kw(v, "powerd") > 0.75 * full,
        what="the web's high demand",
    )
    assert kw(v, "intent") > 140.0
    # the other tab shows the same demand, without touching anything
    wait_for(pages[1], lambda v: kw(v, "powerd") > 0.75 * full, what="the second tab")
    slide(0.0)  # back to the idle stop: the demand falls to the regeneration border
    v = wait_for(page, lambda v: kw(v, "powerd") < 0.05 * full, what="low demand")
    assert kw(v, "lever-pos") < 1e3 * lm.regen_end_m + 10.0


def test_failure_click_reaches_the_host_and_the_screenshot(live):
    """Slow: a click waited on until the host's event comes back to the page, then a
    screenshot of the whole page."""
    _, pages, _ = live
    page = pages[0]
    page.bring_to_front()
    assert wait_for(page, lambda v: v["failures"] is not None)["failures"] == "none"
    page.get_by_role("button", name="Fail ICE").click()
    v = wait_for(page, lambda v: "ice" in (v["failures"] or ""), what="the ICE failure")
    # no case (a)/(b) without the ICE; "-" is no flow at that moment (the idle CI run of
    # 2026-12-24 read "-" there: the click can land where the demand is nil)
    assert v["flow-case"] in {"c", "d", "e", "f", "-"}, v
    wait_for(pages[1], lambda v: "ice" in (v["failures"] or ""), what="the failure in tab 2")
    # the README's screenshot: the controls folded away so that the flight panels show
    for folder in ("Run control", "Failure injection", "Virtual lever"):
        page.get_by_text(folder, exact=True).click()
    close = page.locator(".mantine-Notification-closeButton")
    if close.count():
        close.first.click()  # viser's "software WebGL" notice
    time.sleep(2.0)  # the folders' fold animation, for the screenshot's look (no check on it)
    # on a loaded machine the plots may not have drawn yet: wait (at most 20 s, no failure)
    # until every plot canvas has some ink, so that the README shows them
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and not page.evaluate(_PLOTS_DRAWN):
        time.sleep(0.25)  # polling interval: until the plots have ink
    SCREENSHOT.parent.mkdir(exist_ok=True)
    page.screenshot(path=str(SCREENSHOT))
    assert SCREENSHOT.stat().st_size > 20_000
