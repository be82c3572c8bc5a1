"""`cosim replay` in headless Debian chromium: a recording's timeline moves the aircraft."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from tests.conftest import free_port
from tests.web.test_browser import browser, cosim, kw, seconds, stop, values, wait_for, wait_http

pytestmark = [pytest.mark.browser]
__all__ = ["browser"]  # the module-scoped chromium fixture, shared


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "short.mcap"
    r = subprocess.run(
        [sys.executable, "-m", "cosim", "run", "short", "--mode", "in-process",
         "--record", str(path), "--max-time", "90", "--json"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    return path


def test_replay_timeline_moves_the_aircraft(browser, recording):
    """Slow: a replay server started and its timeline dragged in chromium, each move waited on
    until the 3D view has drawn the aircraft there."""
    port = free_port()
    proc = cosim("replay", str(recording), "--port", str(port))
    url = f"http://127.0.0.1:{port}"
    try:
        wait_http(url, proc)
        page = browser.new_page()
        page.goto(url)
        v0 = wait_for(page, lambda v: v["position"] is not None, 60, "the replay's first frame")
        assert seconds(v0) < 1.0 and v0["phase"] == "takeoff"
        slider = page.get_by_role("slider").first
        slider.focus()
        slider.press("End")
        v1 = wait_for(page, lambda v: seconds(v) > 80.0, what="the end of the timeline")
        assert v1["position"] != v0["position"]
        assert kw(v1, "altitude") > kw(v0, "altitude") + 20.0  # climbed out by then
        root = page.locator(".mantine-Slider-root").first
        v2 = None
        for i in range(5):  # a click can be lost while software WebGL keeps the page busy
            root.scroll_into_view_if_needed()
            track = root.bounding_box()  # where the track is now (the panels can move it)
            f = 2 / 3 - 0.01 * i  # a new value each retry: a click on the same value sends nothing
            page.mouse.click(track["x"] + track["width"] * f, track["y"] + track["height"] / 2)
            try:
                v2 = wait_for(page, lambda v: 45.0 < seconds(v) < 75.0, 8.0, "two thirds")
                break
            except AssertionError:
                continue
        assert v2 is not None, f"the timeline never moved to two thirds: {values(page)}"
        assert v2["position"] not in (v0["position"], v1["position"])
        page.close()
    finally:
        stop(proc)
        out = proc.stderr.read().decode()
        assert "Traceback" not in out, out[-2000:]


def test_replay_of_a_missing_file_is_a_clear_error():
    r = subprocess.run(
        [sys.executable, "-m", "cosim", "replay", "no-such.mcap"], capture_output=True, text=True
    )
    assert r.returncode == 2
    assert re.search(r"no-such\.mcap: no such file", r.stderr) and "Traceback" not in r.stderr
