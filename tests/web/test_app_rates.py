"""The render thread's schedules (web/app.py `WebApp._due`): each part of a frame at its own rate
within the 25 Hz frames, the rate kept on average (no drift, no rounding to a frame multiple)."""

from __future__ import annotations

import contextlib
from types import SimpleNamespace

import pytest

from tests.web.test_view import ac
from web.app import PANEL_RATE_HZ, WebApp
from web.tabs import LIGHT_SCENE_RATE_HZ, LightTabs


def _count(rate_Hz: float, frames_Hz: float = 25.0, seconds: float = 20.0, jitter_s: float = 0.0):
    app = SimpleNamespace(_due_at={}, rate_Hz=frames_Hz)
    n = round(seconds * frames_Hz)
    times = [k / frames_Hz + (jitter_s if k % 7 == 3 else 0.0) for k in range(n)]
    return sum(WebApp._due(app, "x", rate_Hz, t) for t in times)  # type: ignore[arg-type]


@pytest.mark.parametrize("rate_Hz", [PANEL_RATE_HZ, 5.0, 1.0, 25.0, 2.0])
def test_each_part_goes_at_its_rate_within_the_frames(rate_Hz):
    assert abs(_count(rate_Hz) - 20.0 * rate_Hz) <= 1


def test_a_late_frame_does_not_make_it_catch_up():
    # every 7th frame 15 ms late: still the rate on average, never two updates for one
    assert abs(_count(PANEL_RATE_HZ, jitter_s=0.015) - 20.0 * PANEL_RATE_HZ) <= 2
    app = SimpleNamespace(_due_at={}, rate_Hz=25.0)
    assert WebApp._due(app, "x", 10.0, 0.0)  # type: ignore[arg-type]
    assert WebApp._due(app, "x", 10.0, 5.0)  # type: ignore[arg-type]  # 5 s stall: one update
    assert not WebApp._due(app, "x", 10.0, 5.04)  # type: ignore[arg-type]


class _Camera:
    """viser 1.1.1's camera handle as far as the follow camera uses it: `update_timestamp`
    asserts until the tab has reported its camera."""

    def __init__(self, known: bool) -> None:
        self.known = known
        self.position = self.look_at = self.up_direction = None

    @property
    def update_timestamp(self) -> float:
        assert self.known
        return 1.0


class _Client:
    def __init__(self, cid: int, known: bool) -> None:
        self.client_id = cid
        self.camera = _Camera(known)

    def atomic(self):
        return contextlib.nullcontext()


def test_follow_camera_waits_for_a_tab_to_report_its_camera():
    """A tab that has not reported its camera yet is left alone (viser's setters would fail)
    and placed by a later call (every scene frame calls it: a new tab on a paused replay once
    stayed at the initial camera); a tab with a camera is placed behind the aircraft."""
    snap = SimpleNamespace(aircraft=ac(1.0, 500.0))
    early, ready = _Client(1, False), _Client(2, True)
    WebApp._follow(None, early, snap)  # type: ignore[arg-type]
    WebApp._follow(None, ready, snap)  # type: ignore[arg-type]
    assert early.camera.position is None
    assert ready.camera.position is not None and 470.0 < ready.camera.position[0] < 500.0
    early.camera.known = True
    WebApp._follow(None, early, snap)  # type: ignore[arg-type]
    assert early.camera.position is not None


def _tabs_app(tabs: dict[int, object], scene_rate_Hz: float = 25.0) -> WebApp:
    app = object.__new__(WebApp)  # the rate logic only: no viser server is started
    app.server = SimpleNamespace(get_clients=lambda: dict(tabs))  # type: ignore[assignment]
    app.scene_rate_Hz = scene_rate_Hz
    app.light_scene_rate_Hz = min(LIGHT_SCENE_RATE_HZ, scene_rate_Hz)
    app.light_tabs = LightTabs()
    return app


def test_the_scene_goes_at_the_light_rate_only_while_every_tab_has_said_it_draws_light():
    """A tab in the light 3D mode clicks web/tabs.py LIGHT_BUTTON (web/view3d.js); the scene is sent at
    8 Hz only while every connected tab has; a tab that has not said (a GPU, ?full3d, an old
    page) keeps it at the full rate: the ablation, one untold tab among told ones."""
    tabs: dict[int, object] = {}
    app = _tabs_app(tabs)
    assert app.scene_rate() == 25.0  # no tab
    tabs[1] = _Client(1, True)
    assert app.scene_rate() == 25.0  # a tab that has not said
    app.light_tabs.told(SimpleNamespace(client_id=1, client=tabs[1]))
    assert app.scene_rate() == LIGHT_SCENE_RATE_HZ == 8.0
    assert app.scene_sending() == (8.0, True)  # what the bus panel says
    tabs[2] = _Client(2, True)
    assert app.scene_rate() == 25.0  # a second tab, in full
    app.light_tabs.told(SimpleNamespace(client_id=None, client=None))  # no client: nothing
    app.light_tabs.told(SimpleNamespace(client_id=2, client=None))  # handled after it left
    assert app.scene_rate() == 25.0
    del tabs[2]
    app.light_tabs.gone(_Client(2, True))  # type: ignore[arg-type]
    assert app.scene_rate() == 8.0
    del tabs[1]
    app.light_tabs.gone(_Client(1, True))  # type: ignore[arg-type]
    assert app.light_tabs.ids == set() and app.scene_rate() == 25.0
    # a full rate below the light one is never raised by it
    slow = _tabs_app({3: _Client(3, True)}, scene_rate_Hz=5.0)
    slow.light_tabs.told(SimpleNamespace(client_id=3, client=object()))
    assert slow.scene_sending() == (5.0, True)  # light, at the lower full rate


def test_the_bus_panel_says_at_what_rate_the_scene_is_sent_and_why():
    from web.panels import bus_html
    from web.view import View

    snap = View().snapshot()
    assert "scene-rate" not in bus_html(snap)
    light = bus_html(snap, "live", (8.0, True))
    assert "<b id='scene-rate'>8 Hz</b> (every tab draws it light)" in light
    assert "(a tab draws it in full)" in bus_html(snap, "live", (25.0, False))


def test_the_page_clicks_the_button_the_server_makes():
    """web/view3d.js finds the button by its label: the two copies of it must agree (a changed
    label would leave every tab at the full rate, silently)."""
    from pathlib import Path

    from web.tabs import LIGHT_BUTTON

    js = (Path(__file__).parents[2] / "web" / "view3d.js").read_text()
    assert f'const LABEL = "{LIGHT_BUTTON}";' in js
