"""The NASA-TLX form in the browser (web/tlx.py), filled in by real chromium.

A person's tab shows a viser page (the web view of the trial); the page's server stops, as the
view does when the trial ends, and the experiment's TLX hook serves the form on the same port:
the same tab, never reloaded, turns into the form, the six sliders are set from the keyboard,
Submit is pressed, and the hook returns the `tlx_*` columns of the trial's row (raw TLX = the
mean of the six, Hart 2006)."""

from __future__ import annotations

import io
import threading
import time

import pytest

from cosim.experiments.sessions import TLX_SCALES
from cosim.experiments.trials import _tlx
from tests.conftest import free_port
from tests.web.test_browser import browser  # noqa: F401  (the chromium fixture)

pytestmark = [pytest.mark.browser, pytest.mark.bus]

RATINGS = {
    "mental": 70.0,
    "physical": 35.0,
    "temporal": 55.0,
    "performance": 20.0,
    "effort": 60.0,
    "frustration": 0.0,
}


def test_tlx_form_in_the_same_tab_after_the_view(browser):  # noqa: F811
    """Slow: a viser server with the view, then the NASA-TLX form, filled in and submitted in
    chromium, each step waited on in the page."""
    import viser

    port = free_port()
    url = f"http://127.0.0.1:{port}"
    view = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    view.gui.add_markdown("the flight view")
    page = browser.new_page()
    try:
        page.goto(url, timeout=180_000)  # a loaded machine serves the page slowly
        page.get_by_text("the flight view").wait_for(timeout=180_000)
        view.stop()  # the trial ends: the view goes away

        out: dict = {}
        stream = io.StringIO()
        hook = threading.Thread(
            target=lambda: out.update(_tlx(url, "trial 1/6 (c000-r00)", stream)), daemon=True
        )
        hook.start()
        submit = page.get_by_role("button", name="Submit")
        submit.wait_for(timeout=180_000)  # the same tab reconnected to the form
        assert "NASA-TLX: the form is at" in stream.getvalue()
        thumbs = page.locator(".mantine-Slider-thumb")
        assert thumbs.count() == len(TLX_SCALES)
        for i, (key, _) in enumerate(TLX_SCALES):
            thumb = thumbs.nth(i)
            thumb.scroll_into_view_if_needed()
            thumb.focus()
            # the page's keyboard, on the focused thumb (a locator's press checks the element
            # again for every key: 0.2 s a press, 9 of the test's 18 s)
            page.keyboard.press("Home")
            for _ in range(int(RATINGS[key] / 5)):
                page.keyboard.press("ArrowRight")
            deadline = time.monotonic() + 10.0
            while thumb.get_attribute("aria-valuenow") != f"{RATINGS[key]:g}":
                assert time.monotonic() < deadline, f"{key}: {thumb.get_attribute('aria-valuenow')}"
                time.sleep(0.05)  # polling interval: until the thumb shows its value
        # viser's page sends a slider's new value at most every 50 ms (the throttle of its GUI
        # messages, client/src/ControlPanel/Generated.tsx), the last one from a timer: a timer
        # of the page's, set now for 50 ms, runs after that one (a page's timers run in the
        # order of their deadlines), so the last value is on the websocket before the click
        page.evaluate("() => new Promise((done) => setTimeout(done, 50))")
        submit.click()
        hook.join(timeout=30.0)
        assert not hook.is_alive(), "Submit never reached the form"
    finally:
        page.close()
    assert {k: out[f"tlx_{k}"] for k in RATINGS} == RATINGS
    assert out["tlx_raw"] == pytest.approx(sum(RATINGS.values()) / 6)
