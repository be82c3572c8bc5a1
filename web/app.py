"""The viser server: draws a `View` in the browser, live or replayed, at `rate_Hz` (>= 20 Hz).

`WebApp(view, controls=...)` builds the scene and the GUI once, then a render thread takes a
`Snapshot` of the view each frame and pushes only what changed. Every browser tab that connects
sees the same run (the GUI state is shared; the follow camera is set for each tab).

Live: `controls` publish on the bus (`web/live.py`): run control as `cmd/<name>` Commands, the
virtual lever as LeverIntent(source="web"). Replay: `replay` (a `web.replay.Player`) gets a
timeline slider, play/pause and a speed. The server binds 127.0.0.1 unless told otherwise
(viser's own default is every interface).
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import viser

from lever.mapping import PowerLeverMap
from web import instruments, panels, plots, scene
from web.app_gui import build_controls, build_replay_gui, show_run_settings
from web.tabs import LIGHT_BUTTON, LIGHT_SCENE_RATE_HZ, LightTabs
from web.view import Snapshot, View
from web.viser_loop import ViserLoop

log = logging.getLogger("web.app")

LEVER_OFFSET_M = (-6.0, 6.0, 1.5)
"""Where the lever is drawn, in the aircraft's heading frame: beside the left wing tip."""
CAMERA_OFFSET_M = (-17.0, 8.0, 6.5)
"""Follow camera, in the aircraft's heading frame: behind, to the left, above."""
SKY_RGB = ((110, 160, 220), (228, 238, 248))
"""The sky's gradient, top to bottom: viser's background image, or in the light 3D mode the
canvas's CSS background (web/view3d.js: the same colours)."""
_UNSET = object()
PANEL_RATE_HZ = 10.0
"""The figures' panels are redrawn at most this often (the pictures at 5 Hz, the map at 1 Hz):
each panel update re-renders its HTML in the page, and at 25 Hz they were, with the plots,
what kept the page's main thread busy at x10 (docs/web.md). 10 Hz still reads as live."""
PLOT_RATE_HZ = 10.0
"""The plots' samples are sent at most this often: the page redraws its plots at most 10 times a
second (`web/plots.js`, one pass every 100 ms), so a tail sent at 25 Hz was set (its innerHTML
parsed again) 2.5 times for each pass that drew it."""
_CHEAP: dict[str, Any] = {"material": "toon3", "cast_shadow": False, "receive_shadow": False}
_SHADED: dict[str, Any] = {"material": "toon5", "cast_shadow": False, "receive_shadow": False}


@dataclass
class Controls:
    """What the live view's controls do (publishers on the bus, given by web/live.py)."""

    command: Callable[[str, str], None]
    """command(name, value): publish Command(name, value) on cmd/<name>."""
    intent: Callable[[float], None]
    """intent(position_m): publish LeverIntent(position_m, source="web") on lever/intent."""
    scenarios: tuple[str, ...] = ("default",)

    def send_each(self, name: str, values: tuple[str, ...], _event: Any = None) -> None:
        """A button's callback (through functools.partial): command `name` with each value."""
        for v in values:
            self.command(name, v)


@dataclass
class FrameStats:
    frames: int = 0
    last_frame_s: float = 0.0
    frame_times_s: list[float] = field(default_factory=list)

    def rate_Hz(self) -> float:
        ts = self.frame_times_s[-50:]
        return (len(ts) - 1) / (ts[-1] - ts[0]) if len(ts) > 2 and ts[-1] > ts[0] else 0.0


def _camera_known(client: Any) -> bool:
    """True once the tab has reported its camera (viser 1.1.1 asserts on an unset one)."""
    try:
        return client.camera.update_timestamp > 0.0
    except AssertionError:
        return False


def _heading_R(heading_rad: float) -> np.ndarray:
    yaw = math.pi / 2 - heading_rad
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


class WebApp:
    # set by web/app_gui.py when it builds the controls (live) or the timeline (replay)
    timeline: Any
    speed_dd: Any
    scenario_dd: Any
    fly: Any
    lever_slider: Any
    demand_md: Any

    def __init__(
        self,
        view: View,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        controls: Controls | None = None,
        replay: Any = None,
        airfield: Any | None = None,
        lever_map: PowerLeverMap | None = None,
        rate_Hz: float = 25.0,
        scene_rate_Hz: float | None = None,
        panel_rate_Hz: float | None = None,
        plot_rate_Hz: float | None = None,
        title: str = "flightdeck-cosim",
        mode: str | None = None,
    ) -> None:
        self.view = view
        self.controls = controls
        self.replay = replay
        self.mode = mode or ("replay" if replay is not None else "live")
        self.lever_map = lever_map or view.lever_map
        self.rate_Hz = rate_Hz
        self.scene_rate_Hz = min(scene_rate_Hz or rate_Hz, rate_Hz)
        """The 3D scene's own update rate (the plots go at `rate_Hz`), while a tab draws its
        3D view in full (a GPU, `?full3d`, or a tab that has not said)."""
        self.light_scene_rate_Hz = min(LIGHT_SCENE_RATE_HZ, self.scene_rate_Hz)
        """The scene's update rate while every tab connected draws its 3D view light."""
        self.light_tabs = LightTabs()
        self.panel_rate_Hz = min(panel_rate_Hz or PANEL_RATE_HZ, rate_Hz)
        """The figures' panels' update rate (flight, power flow, energy, cues)."""
        self.plot_rate_Hz = min(plot_rate_Hz or PLOT_RATE_HZ, rate_Hz)
        """The plots' samples' update rate (new chunks and the tails)."""
        self._due_at: dict[str, float] = {}
        self.stats = FrameStats()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_html: dict[str, str] = {}
        self._trail_epoch = -1
        self._trail_done = 0
        self._trail_chunks: list[Any] = []
        self._trail_tail: Any = None
        self._zones_key: Any = None
        self._prop_angle = 0.0
        self._failed = 0
        self._keys: dict[str, Any] = {}
        self.server = viser.ViserServer(host=host, port=port, label=title, verbose=False)
        self.viser = ViserLoop(self.server)
        """Every viser call goes through it, onto viser's event loop (web/viser_loop.py)."""
        # built on the loop too: a tab may connect as soon as the server is up
        self.viser.call(self._build, airfield, title)

    def _build(self, airfield: Any | None, title: str) -> None:
        self.server.gui.configure_theme(
            # medium (not large) controls and a 300 px plot panel: at 1280 x 800 the 3D view
            # keeps at least half the width
            control_width="medium",
            show_share_button=False,
            brand_color=(40, 90, 170),
        )
        self.server.scene.set_up_direction("+z")
        self._build_scene(airfield)
        self._build_gui(title)
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self.light_tabs.gone)

    # ---- build ---------------------------------------------------------------------------------

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def _build_scene(self, airfield: Any | None) -> None:
        sc = self.server.scene
        # Cheap materials only: software WebGL (no GPU) renders a full-screen PBR ground at
        # ~1 frame/s on a loaded machine, the toon material at ~50 (measured, docs/web.md).
        gv, gf = scene.ground_mesh()
        sc.add_mesh_simple("/ground", gv, gf, color=(178, 204, 158), **_CHEAP)
        for name, (segs, rgb) in scene.ground_grid().items():
            sc.add_line_segments(
                f"/grid/{name}", segs, rgb, thickness=1.0, thickness_units="screen"
            )
        # no shadows and no environment map: nothing here receives a shadow, the materials
        # are toon (no image-based lighting), and viser's defaults (three shadow-casting cascaded
        # lights, an HDR environment) cost every frame in software WebGL (docs/web.md)
        sc.configure_default_lights(enabled=True, cast_shadow=False)
        sc.configure_environment_map(None)
        sky = np.linspace(*SKY_RGB, 96)[:, None, :].repeat(4, axis=1)
        sc.set_background_image(sky.astype(np.uint8), format="png")
        rw = scene.runway_from_airfield(airfield)  # (none given: LJMB's)
        v, f = scene.runway_mesh(rw)
        sc.add_mesh_simple("/runway", v, f, color=(95, 95, 100), **_CHEAP)
        sc.add_line_segments(
            "/runway/markings", scene.runway_markings(rw), (245, 245, 245), thickness=1.0
        )
        self.aircraft = sc.add_frame("/aircraft", show_axes=False)
        for name, mesh in scene.aircraft_meshes().items():
            if name == "prop":
                continue
            sc.add_mesh_simple(
                f"/aircraft/{name}", mesh.vertices, mesh.faces, color=mesh.rgb, **_SHADED
            )
        self.prop = sc.add_frame("/aircraft/hub", show_axes=False, position=scene.PROP_HUB_M)
        pm = scene.aircraft_meshes()["prop"]
        sc.add_mesh_simple("/aircraft/hub/prop", pm.vertices, pm.faces, color=pm.rgb, **_SHADED)
        # the lever, 20x life size, beside the aircraft (heading frame)
        S = scene.LEVER_SCALE
        self.lever = sc.add_frame("/lever", show_axes=False)
        sv, sf = scene.lever_slot(self.lever_map)
        sc.add_mesh_simple("/lever/slot", sv, sf, color=(60, 64, 72), scale=S, **_SHADED)
        sc.add_line_segments(
            "/lever/ticks",
            scene.slot_ticks(self.lever_map),
            (230, 230, 230),
            thickness=2.0,
            thickness_units="screen",
            scale=S,
        )
        hv, hf = scene.lever_handle()
        self.handle = sc.add_mesh_simple(
            "/lever/handle", hv, hf, color=(20, 20, 24), scale=S, **_SHADED
        )
        self.zone_lines: Any = None
        # line segments, not add_arrows: viser's arrows cost ~1 frame/s in software WebGL
        self.arrow = sc.add_line_segments(
            "/lever/force",
            scene.force_arrow(0.0, 0.0),
            (220, 30, 160),
            thickness=5.0,
            thickness_units="screen",
            scale=S,
        )
        self.lever_label = sc.add_label(
            "/lever/label", "power lever", position=(0.0, 0.03 * S, 0.07 * S)
        )
        self.server.initial_camera.position = CAMERA_OFFSET_M
        self.server.initial_camera.look_at = (0.0, 4.0, 0.0)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)

    def _build_gui(self, title: str) -> None:
        gui = self.server.gui
        gui.add_markdown(f"**{title}**: {'replay' if self.mode == 'replay' else 'live run'}")
        self.follow = gui.add_checkbox(
            "Follow camera", True, hint="the camera follows the aircraft"
        )
        if self.mode == "replay":
            build_replay_gui(self)  # the timeline first: it is what a replay is for
        elif self.controls is not None:
            build_controls(self)
        with gui.add_folder("Instruments"):
            self.h_adi = gui.add_html("")
            self.h_strip = gui.add_html("")
        with gui.add_folder("Flight"):
            self.h_status = gui.add_html(panels.status_html(self.view.snapshot()))
        with gui.add_folder("Power flow"):
            self.h_flow = gui.add_html("")
            self.h_energy = gui.add_html("")
        with gui.add_folder("Cues, lever, failures"):
            self.h_cues = gui.add_html("")
        with gui.add_folder("Mission summary", expand_by_default=True):
            self.h_summary = gui.add_html(panels.summary_html(self.view.snapshot()))
        # plots and bus health in a second panel, docked left
        self.side = gui.add_panel()
        with self.side.add_tab("Plots"):
            self._build_plots()
        with self.side.add_tab("Map"):
            self.h_map = gui.add_html("")
        with self.side.add_tab("Bus health"):
            self.h_bus = gui.add_html("")
            self.h_events = gui.add_html("")
        self.side.dock_left()
        self.side.set_width(300)

    def _build_plots(self) -> None:
        gui, v = self.server.gui, self.view
        gui.add_html(plots.loader_html())
        specs = (
            plots.PlotSpec(
                "power",
                "Power (kW)",
                (("demanded", "#d33"), ("available", "#28a"), ("delivered", "#2a6")),
                v.power.params.capacity,
                v.power.params.window_s,
                digits=(1, 1, 1),
            ),
            plots.PlotSpec(
                "soc",
                "State of charge (%)",
                (("SoC", "#e90"),),
                v.soc.params.capacity,
                v.soc.params.window_s,
                aspect=2.6,
                digits=(2,),
            ),
            plots.PlotSpec(
                "lever",
                "Lever position (mm)",
                (("position", "#333"), ("intent", "#88c")),
                v.lever_track.params.capacity,
                v.lever_track.params.window_s,
                aspect=2.6,
                digits=(1, 1),
            ),
            plots.PlotSpec(
                "force",
                "Force (N)",
                (("reference", "#28a"), ("measured", "#d33"), ("error", "#999")),
                v.force.params.capacity,
                v.force.params.window_s,
                digits=(1, 1, 1),
            ),
        )
        # the samples in a folder of their own, folded (its elements are hidden anyway)
        data = gui.add_folder("Plot samples", expand_by_default=False)
        self.plots = [plots.PlotStream(gui, spec, data, own_tail=False) for spec in specs]
        with data:  # the four plots' tails in one element: one update a frame, not four
            self.h_tails = gui.add_html("")
            # clicked by a tab whose 3D view is light (web/view3d.js; web/tabs.py, scene_rate)
            light = gui.add_button(LIGHT_BUTTON, hint="clicked by the page itself")
            light.on_click(self.light_tabs.told)

    # ---- per client ----------------------------------------------------------------------------

    def _on_connect(self, client: viser.ClientHandle) -> None:
        snap = self.view.snapshot()  # (in viser's thread pool)
        if snap.aircraft is not None:
            self.viser.post(self._follow, client, snap)

    def _follow(self, client: viser.ClientHandle, snap: Snapshot) -> None:
        """Put `client`'s camera behind the aircraft, once the tab has reported its camera:
        before that viser 1.1.1's camera setters fail (its camera state is unset); a tab that
        connected to a paused replay stayed at the initial camera (seen 2 times in 6)."""
        ac = snap.aircraft
        if ac is None or not _camera_known(client):
            return
        R = _heading_R(ac.heading_rad)
        p = np.array([ac.east_m, ac.north_m, ac.up_m])
        with client.atomic():
            client.camera.up_direction = (0.0, 0.0, 1.0)
            client.camera.position = p + R @ np.array(CAMERA_OFFSET_M)
            client.camera.look_at = p + R @ np.array((0.0, -2.5, -1.0))

    # ---- frames --------------------------------------------------------------------------------

    def start(self) -> WebApp:
        self._thread = threading.Thread(target=self._loop, name="web-render", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.server.stop()

    def _loop(self) -> None:
        period = 1.0 / self.rate_Hz
        next_t = time.monotonic()
        last = next_t
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                if self.replay is not None:
                    self.replay.advance(now - last)
                last = now
                self.render()
                self._hold_lever(now)
            except Exception:  # the view must never die from one bad frame
                self._failed += 1
                if self._failed <= 3:  # a few reports, not one a frame
                    log.exception("render failed")
            next_t += period
            delay = next_t - time.monotonic()
            if delay < -period:  # fell behind: do not try to catch up
                next_t = time.monotonic()
                delay = 0.0
            self._stop.wait(max(delay, 0.0))

    _HOLD_PERIOD_S = 0.1

    def _hold_lever(self, now: float) -> None:
        """While the user flies with the virtual lever, keep sending the slider's intent (10 Hz),
        as a hand keeps holding a lever: a lost message, or a host that starts listening late,
        does not leave the lever with a stale intent."""
        fly = getattr(self, "fly", None)
        if self.controls is None or fly is None or not fly.value:
            return
        if now - getattr(self, "_held_at", -math.inf) >= self._HOLD_PERIOD_S:
            self._held_at = now
            self.controls.intent(self.lever_slider.value / 1e3)

    def _html(self, name: str, handle: Any, content: str) -> None:
        if self._last_html.get(name) != content:
            handle.content = content
            self._last_html[name] = content

    def _changed(self, name: str, key: Any) -> bool:
        """True (and remember `key`) if `key` differs from the last frame's: only changes are sent."""
        if self._keys.get(name, _UNSET) == key:
            return False
        self._keys[name] = key
        return True

    def render(self) -> None:
        """Draw one frame from a fresh snapshot (called by the render thread): the panels' HTML
        is made here, the changes are applied on viser's loop (`_apply`), and the frame waits
        for them, so a slow loop slows the frames rather than queueing them."""
        lock = getattr(self.replay, "_lock", None)
        with lock if lock is not None else contextlib.nullcontext():  # never mid-seek
            snap = self.view.snapshot()
        now = time.monotonic()
        self.stats.frames += 1
        self.stats.frame_times_s.append(now)
        del self.stats.frame_times_s[:-100]
        scene = self._due("scene", self.scene_rate(), now)
        plots = self._due("plots", self.plot_rate_Hz, now)
        self.viser.call(
            self._apply, snap, self._frame_html(snap, now), scene, plots, stop=self._stop
        )

    def scene_rate(self) -> float:
        """The 3D scene's update rate now (`scene_sending`)."""
        return self.scene_sending()[0]

    def scene_sending(self) -> tuple[float, bool]:
        """(the 3D scene's update rate now, whether that is the light rate):
        `light_scene_rate_Hz` while every tab draws its 3D view light (web/tabs.py), else
        `scene_rate_Hz`. The bus panel says both."""
        light = self.light_tabs.all_light(self.server.get_clients())
        return (self.light_scene_rate_Hz if light else self.scene_rate_Hz), light

    def _due(self, name: str, rate_Hz: float, now: float) -> bool:
        """True if `name`, updated at `rate_Hz`, is due in this frame: on a schedule of its own
        (10 Hz in 25 Hz frames is 4 frames in 10), half a frame early at most; a schedule
        fallen a period behind (a slow frame) restarts from now rather than catch up."""
        due = self._due_at.get(name)
        if due is not None and now < due - 0.5 / self.rate_Hz:
            return False
        period = 1.0 / rate_Hz
        self._due_at[name] = now + period if due is None or now - due > period else due + period
        return True

    def _frame_html(self, snap: Snapshot, now: float) -> dict[str, str]:
        """The panels' HTML of this frame: the figures at `panel_rate_Hz`, the pictures at 5 Hz
        (~2-3 kB each), the map at 1 Hz; only a panel whose HTML changed is sent (`_html`)."""
        out: dict[str, str] = {}
        if self._due("panels", self.panel_rate_Hz, now):
            out["status"] = panels.status_html(snap)
            out["flow"] = panels.power_flow_html(snap)
            out["energy"] = panels.energy_html(snap)
            out["cues"] = panels.cues_html(snap)
        if self._due("pictures", 5.0, now):
            out["adi"] = instruments.attitude_svg(snap)
            out["strip"] = instruments.lever_strip_svg(snap, self.lever_map)
            out["bus"] = panels.bus_html(snap, self.mode, self.scene_sending())
            out["events"] = panels.events_html(snap)
            out["summary"] = panels.summary_html(snap)
        if self._due("map", 1.0, now):
            out["map"] = instruments.map_svg(snap)
        return out

    def _apply(
        self, snap: Snapshot, html: dict[str, str], scene: bool = True, plots: bool = True
    ) -> None:
        """Push one frame's changes to viser (on its loop): the panels and (if `plots`) the plots'
        samples, then (if `scene`) the 3D scene in a batch of its own. viser's page applies a batch that touches
        the scene only in its next 3D frame, so a panel update sent with the scene would wait
        for the 3D view to render; sent apart it is applied at once."""
        with self.server.atomic():
            for name, content in html.items():
                self._html(name, getattr(self, f"h_{name}"), content)
            if "bus" in html:  # at 5 Hz
                show_run_settings(self, snap)
            if plots:
                self._render_plots(snap)
            if self.mode == "replay":
                rel = round(self.replay.t_s - self.replay.start_s, 1)
                if abs(self.timeline.value - rel) >= 0.1:
                    self.timeline.value = min(max(rel, 0.0), self.timeline.max)
        if not scene:
            return
        with self.server.atomic():
            self._render_scene(snap)
            if self.follow.value and snap.aircraft is not None:
                # every tab at every scene frame, not only when the aircraft moved: viser's
                # setters send nothing when the tab's reported camera is already there, and a
                # tab that missed its placement (a paused replay) gets it at the next frame
                for client in self.server.get_clients().values():
                    self._follow(client, snap)

    def _render_scene(self, snap: Snapshot) -> None:
        ac = snap.aircraft
        if ac is not None and self._changed("ac", id(ac)):
            p = np.array([ac.east_m, ac.north_m, ac.up_m])
            self.aircraft.position = p
            self.aircraft.wxyz = scene.attitude_wxyz(ac.roll_rad, ac.pitch_rad, ac.heading_rad)
            self.lever.position = p + _heading_R(ac.heading_rad) @ np.array(LEVER_OFFSET_M)
            self.lever.wxyz = scene.yaw_wxyz(ac.heading_rad)
        pt = snap.powertrain
        if pt is not None and self._changed("prop", snap.t_s):
            # spin the propeller with the shaft power (a visual cue, not a model of rpm)
            self._prop_angle = (
                self._prop_angle + 0.15 + 0.9 * min(abs(pt.power_shaft_W) / 100e3, 1.0)
            ) % (2 * math.pi)
            self.prop.wxyz = (
                math.cos(self._prop_angle / 2),
                math.sin(self._prop_angle / 2),
                0.0,
                0.0,
            )
        lv = snap.lever
        if lv is not None and self._changed("lever", id(lv)):
            self.handle.position = (lv.position_m * scene.LEVER_SCALE, 0.0, 0.0)
            self.arrow.points = scene.force_arrow(lv.position_m, lv.force_meas_N)
        zkey = (
            snap.scene.bumps if snap.scene is not None else None,
            (snap.scene.return_force if snap.scene is not None else None),
            (snap.scene.graininess if snap.scene is not None else None),
        )
        if zkey != self._zones_key:
            self._zones_key = zkey
            pts, cols = scene.zone_segments(scene.zones(snap.scene, self.lever_map))
            if self.zone_lines is not None:
                self.zone_lines.remove()
                self.zone_lines = None
            if len(pts):
                self.zone_lines = self.server.scene.add_line_segments(
                    "/lever/zones",
                    pts,
                    cols,
                    thickness=6.0,
                    thickness_units="screen",
                    scale=scene.LEVER_SCALE,
                )
        self._render_trail(snap)

    _CHUNK = 200

    def _render_trail(self, snap: Snapshot) -> None:
        """The trail in fixed chunks of _CHUNK segments plus one growing tail: a frame sends only
        the tail, however long the flight."""
        if snap.trail_epoch != self._trail_epoch:
            for h in self._trail_chunks:
                h.remove()
            self._trail_chunks = []
            self._trail_done = 0
            self._trail_epoch = snap.trail_epoch
        pts = snap.trail
        while len(pts) - self._trail_done > self._CHUNK:
            seg, col = scene.trail_segments(
                list(pts[self._trail_done : self._trail_done + self._CHUNK + 1])
            )
            self._trail_chunks.append(
                self.server.scene.add_line_segments(
                    f"/trail/c{len(self._trail_chunks)}",
                    seg,
                    col,
                    thickness=5.0,
                    thickness_units="screen",
                )
            )
            self._trail_done += self._CHUNK
        if not self._changed("trail", (snap.trail_epoch, len(pts))):
            return
        tail = list(pts[self._trail_done :])
        if len(tail) >= 2:
            seg, col = scene.trail_segments(tail)
            if self._trail_tail is None:
                self._trail_tail = self.server.scene.add_line_segments(
                    "/trail/tail", seg, col, thickness=5.0, thickness_units="screen"
                )
            else:
                self._trail_tail.points = seg
                self._trail_tail.colors = col
        elif self._trail_tail is not None:
            self._trail_tail.remove()
            self._trail_tail = None

    def _render_plots(self, snap: Snapshot) -> None:
        for p in self.plots:
            p.sync(self.view, snap.tracks[p.spec.name])
        self._html("tails", self.h_tails, "".join(p.tail_html for p in self.plots))
