"""The live run's controls and the replay's timeline, built into a `WebApp`'s GUI.

Built on viser's event-loop thread (`WebApp` builds everything there, web/viser_loop.py).
The callbacks run in viser's thread pool: what they publish goes straight to the bus, what
they change in the GUI goes back through `app.viser` to the loop.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any

FAILURES = (
    ("Fail ICE", "ice"),
    ("Fail generator", "generator"),
    ("Battery string loss", "battery_string"),
)
SPEEDS = ("0.5", "1", "2", "5", "10", "20", "50")


def demand_text(lever_map: Any, mm: float) -> str:
    return f"demand at {mm:.1f} mm: **{lever_map.demand_W(mm / 1e3) / 1e3:.1f} kW**"


def build_controls(app: Any) -> None:
    """Run control, failure injection and the virtual lever (sets app.speed_dd, scenario_dd,
    fly, lever_slider, demand_md)."""
    gui, c = app.server.gui, app.controls
    assert c is not None
    with gui.add_folder("Run control"):
        run = gui.add_button_group("Run", ("Start", "Pause", "Reset"))

        @run.on_click
        def _(event: Any) -> None:
            c.command({"Start": "start", "Pause": "pause", "Reset": "reset"}[run.value], "")

        speed = gui.add_dropdown("Speed factor", SPEEDS, initial_value="1")
        app.speed_dd = speed

        @speed.on_update
        def _(event: Any) -> None:
            if event.client is not None:
                c.command("speed", speed.value)

        scen = gui.add_dropdown("Scenario", c.scenarios, initial_value=c.scenarios[0])
        app.scenario_dd = scen

        @scen.on_update
        def _(event: Any) -> None:
            if event.client is not None:
                c.command("scenario", scen.value)

        cues = gui.add_checkbox("Haptic cues", True)

        @cues.on_update
        def _(event: Any) -> None:
            if event.client is not None:
                c.command("cues", "on" if cues.value else "off")

    with gui.add_folder("Failure injection"):
        for label, f in FAILURES:
            gui.add_button(label, color="red").on_click(partial(c.send_each, "fail", (f,)))
        every = tuple(f for _, f in FAILURES)
        gui.add_button("Repair all").on_click(partial(c.send_each, "repair", every))

    with gui.add_folder("Virtual lever"):
        app.fly = fly = gui.add_checkbox(
            "Fly with the virtual lever", False, hint="the slider moves the simulated hand"
        )
        L_mm = 1e3 * app.lever_map.stroke_m
        regen_mm = 1e3 * app.lever_map.regen_end_m
        app.lever_slider = slider = gui.add_slider(
            "Lever intent (mm)",
            min=0.0,
            max=L_mm,
            step=0.5,
            initial_value=regen_mm,
            marks=((0.0, "idle"), (regen_mm, "regen"), (L_mm, "full")),
        )
        app.demand_md = gui.add_markdown(demand_text(app.lever_map, regen_mm))

        def show(mm: float, user: bool) -> None:  # on the loop
            app.demand_md.content = demand_text(app.lever_map, mm)
            if user:
                fly.value = True  # moving the slider ticks "fly"

        @slider.on_update
        def _(event: Any) -> None:
            mm, user = slider.value, event.client is not None
            app.viser.post(show, mm, user)
            if user or fly.value:
                c.intent(mm / 1e3)


def build_replay_gui(app: Any) -> None:
    """The replay's timeline, play/pause and speed (sets app.timeline)."""
    gui, rp = app.server.gui, app.replay
    with gui.add_folder("Replay"):
        app.timeline = timeline = gui.add_slider(
            "Timeline (s)",
            min=0.0,
            max=max(rp.duration_s, 0.1),
            step=0.1,
            initial_value=0.0,
        )
        play = gui.add_button_group("Play", ("Play", "Pause"))
        now = f"{rp.speed:g}"
        speed = gui.add_dropdown(
            "Replay speed", SPEEDS if now in SPEEDS else (*SPEEDS, now), initial_value=now
        )

        @timeline.on_update
        def _(event: Any) -> None:
            if event.client is not None:  # a user scrubbed (not our own update)
                rp.seek(rp.start_s + timeline.value)

        @play.on_click
        def _(event: Any) -> None:
            rp.playing = play.value == "Play"

        @speed.on_update
        def _(event: Any) -> None:
            rp.speed = float(speed.value)


def show_run_settings(app: Any, snap: Any) -> None:
    """The dropdowns show the run's real speed and scenario (set from the host's events or
    the measured rate; a value set here is not a user's choice, so nothing is published)."""
    dd = getattr(app, "speed_dd", None)
    if dd is not None and (speed := snap.speed) is not None and not snap.paused:
        # the nearest listed factor if within 10 % (a measured rate), else the value itself
        best = min(SPEEDS, key=lambda v: abs(math.log(float(v) / max(speed, 1e-3))))
        label = best if abs(float(best) / speed - 1) <= 0.1 else f"{speed:.3g}"
        if label not in dd.options:
            dd.options = (*SPEEDS, label)
        if dd.value != label:
            dd.value = label
    sd = getattr(app, "scenario_dd", None)
    if sd is not None and snap.scenario and sd.value != snap.scenario:
        if snap.scenario not in sd.options:
            sd.options = (*sd.options, snap.scenario)
        sd.value = snap.scenario
