"""`cosim run` with its own view in chromium: when the mission ends, the summary stays in the page.

A file of its own, out of test_browser_clock.py (it shares nothing with it): `./test` runs the
browser tests on 2 workers, that file alone on one (tests/conftest.py, BROWSER_ORDER), and
this test on the other (docs/testing.md, "Phases").
"""

from __future__ import annotations

import time

import pytest

from tests.conftest import free_port
from tests.web.test_browser import browser, cosim, stop, wait_http

pytestmark = [pytest.mark.browser, pytest.mark.bus]
__all__ = ["browser"]


def test_cosim_run_keeps_its_view_with_the_mission_summary(browser):
    """`cosim run` with its own view (not `cosim web` started apart): when the mission ends the
    run prints its report and the view stays up (--linger) with the summary in the page.
    Slow: a short mission flown in real time to its end, watched in chromium."""
    port = free_port()
    host = cosim(
        "run", "short", "--mode", "realtime", "--speed", "10", "--listen",
        f"tcp/127.0.0.1:{free_port()}", "--web-port", str(port), "--no-record",
        "--max-time", "40", "--linger", "600",
    )  # fmt: skip
    try:
        url = f"http://127.0.0.1:{port}"
        wait_http(url, host, 120)
        page = browser.new_page()
        page.goto(url)
        end = "() => document.getElementById('summary-end')?.textContent ?? null"
        deadline = time.monotonic() + 300
        while page.evaluate(end) is None:
            assert time.monotonic() < deadline, "no summary in the page"
            assert host.poll() is None, host.stderr.read().decode()[-2000:]
            time.sleep(0.5)  # polling interval: until the page shows the summary
        assert page.evaluate(end) == "time limit 40 s"
        # the report is out (the mission is over) and the view is still serving the summary
        line = host.stdout.readline().decode()
        assert line.startswith("completed:"), line
        time.sleep(2.0)  # a quiet window: nothing takes the summary away
        assert host.poll() is None and page.evaluate(end) == "time limit 40 s"
        t = page.evaluate("() => document.getElementById('summary-time')?.textContent")
        assert 39.0 <= float(t.split()[0]) <= 41.0, t
    finally:
        stop(host)
    assert host.returncode == 0, host.stderr.read().decode()[-2000:]
