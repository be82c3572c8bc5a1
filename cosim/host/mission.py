"""The host loop: a mission scenario flown by the aircraft, the powertrain and the lever.

Time is integer ticks of 10 kHz (cosim/contracts/clock.py). Every exchange step (100 ticks at
100 Hz) is a small schedule of components, each at its rate:

1. due failure injections and repairs are applied to the powertrain (`FailureSchedule`);
2. in the bus modes, the web view's run control and virtual lever (`cosim.host.control`);
3. the pilot gives the hand's intended lever position;
4. the lever link runs one exchange (cue logic -> scene -> 10 kHz device -> lever state);
5. the lever position becomes the power demand (lever/mapping.py), through the fail-safe
   (cosim/host/failsafe.py) when the lever can be lost;
6. the powertrain and JSBSim step at 120 Hz on the tick grid up to the next exchange; the
   delivered shaft power drives the propeller (positive) or is regeneration drag (negative);
7. statistics, the aircraft state at 30 Hz, phase events, the recorder and the observer.

The lever link is `InProcessLink` (no bus: the controller is called directly), `LockstepLink`
or `RealtimeLink` (cosim/host/links.py: `cosim lever` in a subprocess on loopback). This module
imports no bus code unless a bus mode is asked for: the bus side (cosim/host/control.py) is
imported when a bus mode starts, so that an in-process run never loads Zenoh.
"""

from __future__ import annotations

import math
import os
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from aircraft.autopilot import Sensors
from aircraft.model import Aircraft
from cosim.contracts.clock import TICK_HZ
from cosim.contracts.errors import UserError
from cosim.contracts.keys import keys
from cosim.contracts.messages import (
    AircraftState,
    Event,
    HapticScene,
    LeverIntent,
    LeverState,
    PowertrainState,
)
from cosim.host import processes
from cosim.host.failsafe import Failsafe
from cosim.host.lever_link import InProcessLink, LeverLink, lever_spec, make_controller
from cosim.host.pilots import Pilot, ScriptedPilot
from cosim.host.recording import Recorder, scene_content
from cosim.host.result import MissionInterrupted, MissionResult
from cosim.host.run_commands import apply_command
from cosim.host.scenario import (
    FailureEvent,
    FailureSchedule,
    Scenario,
    check_pilot,
    load_scenario,
)
from cosim.host.shutdown import Shutdown
from cosim.host.summary import (
    AIRCRAFT_HZ,
    RunStats,
    bus_summary,
    in_process_messages,
    summary,
)
from lever.cues import CueParams
from lever.mapping import PowerLeverMap
from powertrain.model import Powertrain

if TYPE_CHECKING:  # the bus side is imported only when a bus mode starts (see above)
    from cosim.bus.pacing import Pacer
    from cosim.host.control import RunControl

MODES = ("in-process", "lockstep", "realtime")

Observer = Callable[
    [int, float, AircraftState, PowertrainState, HapticScene | None, LeverState | None], None
]


def _check_mode(mode: str, speed: float, foxglove_port: int | None = None) -> None:
    if mode not in MODES:
        raise UserError(f"unknown mode {mode!r}: one of {', '.join(MODES)}")
    if foxglove_port is not None and mode == "in-process":
        raise UserError("foxglove_port: the in-process mode has no bus to stream from")
    if not (isinstance(speed, int | float) and math.isfinite(speed) and 0.01 <= speed <= 1000):
        raise UserError(f"speed {speed!r}: must be in [0.01, 1000]")


def run_mission(
    scenario: Scenario | str | os.PathLike[str] | None = None,
    mode: str = "in-process",
    pilot: Pilot | None = None,
    record: str | os.PathLike[str] | None = None,
    observer: Observer | None = None,
    *,
    speed: float = 1.0,
    web: bool = False,
    web_port: int | None = None,
    cue_params: CueParams | None = None,
    lever_map: PowerLeverMap | None = None,
    max_time_s: float | None = None,
    run_id: str = "default",
    link: LeverLink | None = None,
    on_start: Callable[[dict[str, Any]], None] | None = None,
    on_event: Callable[[Event], None] | None = None,
    quiet: bool = True,
    listen: str | None = None,
    connect: tuple[str, ...] = (),
    lease_ms: int | None = None,
    zenoh_config: str | None = None,
    foxglove_port: int | None = None,
    keep_web: bool = False,
    web_lever: bool = False,
    scenario_dir: str | os.PathLike[str] | None = None,
    shutdown: Shutdown | None = None,
) -> MissionResult:
    """Fly `scenario` (a Scenario, a file, a built-in name, None = the default mission).

    mode: "in-process" (fastest, no bus), "lockstep" or "realtime" (the lever controller in a
    `cosim lever` subprocess on loopback; realtime is paced by the wall clock x `speed`).
    pilot: who moves the lever (default: the scenario's scripted pilot; None for a web or
    external pilot). record: MCAP path. observer(step, t_s, aircraft, powertrain, scene,
    lever) is called every exchange step. `link` replaces the lever link (tests, experiments;
    run_mission closes it). `on_start(info)` gets the web URL and the ports once everything is
    up; `on_event(ev)` every event as it happens. `listen` is the host's Zenoh endpoint in the
    bus modes (default: tcp/127.0.0.1:7447 in real time when free, else any free loopback
    port); `connect`, `lease_ms` (also the lever controller's) and `zenoh_config` (a JSON5
    file as the base, also the children's) complete its cosim.bus.BusConfig. `foxglove_port`:
    `cosim foxglove` among the children. `keep_web`: the view is left running at a normal end
    (`MissionResult.web`, `cosim run --linger`). `web_lever`: the web's virtual lever may take
    the lever (always when the pilot is "web"); `scenario_dir`: where cmd/scenario may name
    files; `shutdown`: cosim.host.shutdown."""
    _check_mode(mode, speed, foxglove_port)
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    lever_map = lever_map or PowerLeverMap()
    own_pilot = pilot is None
    if pilot is None and scenario.pilot == "scripted":
        pilot = ScriptedPilot.from_scenario(scenario, lever_map)
    check_pilot(scenario, mode, pilot is not None or link is not None)
    host = _Host(scenario, mode, pilot, lever_map, cue_params, speed, max_time_s, run_id, observer)
    host.own_pilot, host.on_event, host.scenario_dir = own_pilot, on_event, scenario_dir
    host.web_lever = web_lever or scenario.pilot == "web"
    procs: list[subprocess.Popen] = []
    interrupted, web_proc = False, None
    try:
        if link is None:
            opts = processes.BusOptions(listen, (*connect,), lease_ms, zenoh_config, foxglove_port)
            link = host.open_link(web_port or 8080 if web else None, opts, procs, quiet)
        host.link = link
        if record is not None:
            metadata = {"scenario": scenario.name, "source": scenario.source, "mode": mode}
            host.recorder = Recorder(record, metadata={**metadata, "seed": str(scenario.seed)})
        if on_start is not None:
            on_start(host.info)
        host.fly()
        # at a normal end the view may stay up with the mission's summary (cosim run --linger)
        web_proc = processes.take(procs, host.info.get("web_pid")) if keep_web else None
    except KeyboardInterrupt:
        interrupted = True
    finally:
        _close(host, link, procs, shutdown, web_proc)
    result = host.result(str(record) if record is not None else None, interrupted)
    result.web = None if interrupted else web_proc
    if interrupted:
        raise MissionInterrupted(result)
    return result


def _close(host: _Host, link: LeverLink | None, procs: list[subprocess.Popen],
           shutdown: Shutdown | None, web_proc: subprocess.Popen | None) -> None:  # fmt: skip
    """The end of every run: the emergency path armed, then the link, children and recorder."""
    if shutdown is not None:
        shutdown.closing(lambda: host.emergency(procs))
    try:
        host.close(link, procs)
    except BaseException:
        processes.stop(web_proc)  # taken out of procs by run_mission: nothing else stops it
        raise


@dataclass(slots=True)
class _Loop:
    """The host loop's state between exchange steps."""

    pt_state: PowertrainState
    ac_state: AircraftState
    failsafe: Failsafe
    failures: FailureSchedule
    stats: RunStats
    pilot: Pilot | None
    phase: str
    sensors: Sensors
    """The aircraft's sensors (updated in place by every step)."""
    exchange_ticks: int
    jsb_Hz: float
    tick: int = 0
    step: int = 0
    jsb_due: int = 0
    ac_due: int = 0
    ac_seq: int = 0
    intent_seq: int = 0
    last_scene: tuple | None = None
    """`scene_content` of the last scene recorded."""
    last_scene_obj: HapticScene | None = None
    """The last scene looked at (a reissued object has the same content)."""
    intent: LeverIntent | None = None
    lever_state: LeverState | None = None
    scene: HapticScene | None = None


class _Host:
    def __init__(
        self,
        scenario: Scenario,
        mode: str,
        pilot: Pilot | None,
        lever_map: PowerLeverMap,
        cue_params: CueParams | None,
        speed: float,
        max_time_s: float | None,
        run_id: str,
        observer: Observer | None,
    ) -> None:
        self.mode = mode
        self.pilot = pilot
        self.map = lever_map
        self.cue_params = cue_params
        self.speed = speed
        self.keys = keys(run_id)
        self.run_id = run_id
        self.observer = observer
        self.link: LeverLink | None = None
        self.recorder: Recorder | None = None
        self.control: RunControl | None = None
        self.pacer: Pacer | None = None
        self.on_event: Callable[[Event], None] | None = None
        self.info: dict[str, Any] = {"mode": mode}
        self.events: list[Event] = []
        self.web_pilot = False
        self.web_lever = False
        self.scenario_dir: str | os.PathLike[str] | None = None
        self.lever_stats: dict[str, Any] | None = None
        """`cosim lever --json`'s statistics at its stop (its bus rejections by reason)."""
        self.own_pilot = False
        self.base_tick, self.runs = 0, 0
        """Ticks flown by earlier runs (a reset continues the clock); runs started so far."""
        self.end_tick = 0
        self.max_time_override = max_time_s
        self.wall_s = 0.0
        self.t_s = 0.0
        self.stats: RunStats | None = None
        self._new_flight(scenario)

    def _new_flight(self, scenario: Scenario) -> None:
        self.sc = scenario
        self.restart: Scenario | None = None
        self.paused = False
        self.cues_on = scenario.cues_on
        override = self.max_time_override
        self.max_time_s = scenario.max_time_s if override is None else override
        self.aircraft = Aircraft(
            plan=scenario.flight_plan(), airfield=scenario.airfield, dt_s=1.0 / scenario.jsbsim_Hz
        )
        self.powertrain = Powertrain(soc0_norm=scenario.soc0_norm, fuel0_kg=scenario.fuel0_kg)

    def reset(self, scenario: Scenario) -> None:
        """Start over (the web view's reset or scenario choice): new aircraft and powertrain,
        the same link, bus, processes and recording; simulation time carries on."""
        self._new_flight(scenario)
        if self.own_pilot:
            scripted = scenario.pilot == "scripted"
            self.pilot = ScriptedPilot.from_scenario(scenario, self.map) if scripted else None
        self.base_tick = self.end_tick

    # -- links -------------------------------------------------------------------------------

    def open_link(
        self,
        web_port: int | None,
        opts: processes.BusOptions,
        procs: list[subprocess.Popen],
        quiet: bool,
    ) -> LeverLink:
        """In-process: the controller itself. Bus modes: the bus, `cosim lever` (and `cosim web`
        on `web_port`) and the link to it (cosim.host.control)."""
        if self.mode == "in-process":
            return InProcessLink(make_controller(self.sc, self.cue_params, self.map))
        from cosim.host import control  # a bus mode: see the module's doc

        spec = lever_spec(self.sc, self.cue_params, self.map)
        external = self.sc.pilot == "external"  # a real lever on the bus renders the scenes
        run = control.start(
            self.mode,
            self.run_id,
            spec,
            self.speed,
            external,
            opts,
            web_port,
            procs,
            quiet,
            self.web_lever,
        )
        self.control = run.control
        self.info.update(run.info)
        return run.link

    def close(self, link: LeverLink | None, procs: list[subprocess.Popen]) -> None:
        """The recording first (its footer never waits on the bus), then the link, the children
        (their process groups, within ~2 s), the bus's readers (counted out) and the bus."""
        try:
            if self.recorder is not None:
                self.recorder.close()
        finally:
            try:
                if link is not None:
                    link.close()
            finally:
                processes.stop_all(procs)
                if procs:
                    self.lever_stats = processes.last_json(procs[0])
                processes.release(procs)
                if self.control is not None:  # the summary's counts complete (docs/bus.md)
                    self.control.bus.finish_readers(0.5)
                    self.control.bus.close()

    def emergency(self, procs: list[subprocess.Popen]) -> None:
        """The cleanup watchdog's last resort: children killed, the recording handed to its
        writer process (which ends the file on its own once this process is gone)."""
        for p in procs:
            processes.kill_group(p)
        if self.recorder is not None:
            self.recorder.close(timeout_s=1.0)

    # -- run control from the bus (the web view's buttons) ---------------------------------------

    def _commands(self, control: RunControl, t_s: float) -> None:
        """Apply the Commands that arrived on cmd/* (fail, repair, cues, pause, resume, speed)."""
        for c in control.commands():  # known names only (RunControl refuses the rest)
            if self.recorder is not None:
                self.recorder.write(control.command_key(c.name), t_s, c)
            apply_command(self, c, t_s)
        for ev in control.pop_events():
            self._event(t_s, ev.kind, ev.detail)

    def _refused(self, name: str, why: str) -> None:
        if self.control is not None:
            self.control.bus.stats.refused(self.keys.cmd(name), why)

    def _control(self, control: RunControl, loop: _Loop, t_s: float) -> None:
        """Run control and the virtual lever (its first intent takes the lever from the pilot);
        while paused, wait here (the link reads what waits for it: `pump`)."""
        self._commands(control, t_s)
        web = control.web_intent()
        if web is not None and not self.web_pilot:
            self.web_pilot = True
            self._event(t_s, "pilot", "web: the virtual lever has the lever")
        if self.web_pilot:
            loop.pilot = None
            loop.intent = web if web is not None else loop.intent
        pacer, link = self.pacer, self.link
        while self.paused:
            time.sleep(0.01)
            self._commands(control, t_s)
            if link is not None:
                link.pump()  # and a frame now and then (a real device's handle still moves)
                parts = (
                    loop.ac_state,
                    loop.pt_state,
                    loop.intent,
                    link.newest_state,
                    link.last_scene,
                )
                control.observe(t_s, *parts, idle=True)
            if not self.paused and pacer is not None:
                pacer.reset()
        if pacer is not None:
            period_s = self.sc.exchange_ticks / TICK_HZ / self.speed
            if pacer.period_s != period_s:
                pacer.set_period(period_s)
            reached = pacer.watch.update(t_s, self.speed)  # said at once, the run slows down
            if reached is not None:
                detail = f"x{self.speed:g} asked, x{reached:.3g} reached"
                self._event(t_s, "speed_not_held", detail, reached)

    # -- events --------------------------------------------------------------------------------

    def _event(self, t_s: float, kind: str, detail: str = "", value: float = 0.0) -> None:
        self._emit(Event(t_s=t_s, kind=kind, detail=detail, value=value))

    def _emit(self, ev: Event) -> None:
        self.events.append(ev)
        if self.recorder is not None:
            self.recorder.write(self.keys.events, ev.t_s, ev)
        if self.control is not None:
            self.control.flush()  # the state before the event goes first
            self.control.events.put(ev, t_s=ev.t_s)
        if self.on_event is not None:
            self.on_event(ev)

    def _apply(self, t_s: float, f: FailureEvent) -> None:
        if f.action == "inject":
            self.powertrain.inject(f.failure)
            self._event(t_s, "failure", f.failure)
        else:
            self.powertrain.repair(f.failure)
            self._event(t_s, "repair", f.failure)

    # -- the loop ------------------------------------------------------------------------------

    def fly(self) -> None:
        """Fly the scenario, then again after each reset the web view asks for."""
        self.run()
        while self.restart is not None:
            self.reset(self.restart)
            self.run()

    def _start(self) -> _Loop:
        sc, ac, pt = self.sc, self.aircraft, self.powertrain
        t0 = self.base_tick / TICK_HZ
        self.runs += 1  # the start event's value and its frames' run (ObserverFrame)
        self._event(t0, "start", sc.name, float(self.runs))  # the mode: the recording's metadata
        self._event(t0, "phase", ac.phase)
        pt_state = pt.state(t0, seq=0)
        loop = _Loop(
            pt_state=pt_state,
            ac_state=ac.state(t0, seq=0),
            failsafe=Failsafe(initial_demand_W=self.map.demand_W(sc.lever_position0_m)),
            failures=FailureSchedule(sc.failures),
            stats=RunStats(pt_state.soc_norm),
            pilot=self.pilot,
            phase=ac.phase,
            sensors=ac.sensors,
            exchange_ticks=sc.exchange_ticks,
            jsb_Hz=sc.jsbsim_Hz,
        )
        self.stats = loop.stats
        if self.control is not None and self.link is not None:  # its first frame, at its start
            parts = (loop.ac_state, pt_state, None, self.link.newest_state, self.link.last_scene)
            self.control.new_run(self.runs, t0, *parts, external=sc.pilot == "external")
        if self.mode == "realtime":
            from cosim.bus.pacing import REALTIME_SPIN_NORM, Pacer  # a bus mode: module doc

            self.pacer = Pacer(
                sc.exchange_ticks / TICK_HZ / self.speed, spin_norm=REALTIME_SPIN_NORM
            )
        return loop

    def run(self) -> None:
        """One flight, one exchange step at a time, until it completes, the time limit or a
        reset."""
        loop = self._start()
        link, control, pacer, failures = self.link, self.control, self.pacer, loop.failures
        assert link is not None
        # the fail-safe only matters where the lever can be lost (over the bus, a given link)
        use_failsafe = control is not None or not isinstance(link, InProcessLink)
        base = self.base_tick
        max_tick = round(self.max_time_s * TICK_HZ)
        wall0 = time.perf_counter()
        try:
            while True:
                t = (base + loop.tick) / TICK_HZ
                if t >= failures.next_pending_t_s or loop.tick / TICK_HZ >= failures.next_t_s:
                    for f in failures.due(t, loop.tick / TICK_HZ):
                        self._apply(t, f)
                if control is not None:
                    self._control(control, loop, t)
                demand_W = self._lever(link, loop, t, use_failsafe)
                self._physics(loop, demand_W)
                t = (base + loop.tick) / TICK_HZ
                loop.pt_state = self.powertrain.state(t, seq=loop.step)
                self._after_step(loop, t)
                if self._finished(t, loop.tick >= max_tick):
                    break
                if pacer is not None:
                    pacer.wait()
        finally:
            loop.stats.steps = loop.step
            self.t_s = loop.tick / TICK_HZ
            self.end_tick = base + loop.tick
            self.wall_s = time.perf_counter() - wall0

    def _lever(self, link: LeverLink, loop: _Loop, t: float, use_failsafe: bool) -> float:
        """The pilot's intent, the lever's exchange, the demand (through the fail-safe)."""
        pilot = loop.pilot
        if pilot is not None:
            x = pilot.intent_m(t, loop.ac_state, loop.pt_state, loop.lever_state)
            loop.intent_seq += 1
            loop.intent = LeverIntent(seq=loop.intent_seq, t_s=t, position_m=x, source="pilot")
        lever_state = link.exchange(loop.step, t, loop.pt_state, loop.intent, self.cues_on)
        loop.lever_state = lever_state
        loop.scene = link.last_scene
        if not use_failsafe:
            assert lever_state is not None  # an in-process lever is never lost
            return self.map.demand_W(lever_state.position_m)
        healthy = lever_state is not None and link.healthy
        lever_demand = self.map.demand_W(lever_state.position_m) if lever_state else None
        failsafe = loop.failsafe
        demand = failsafe.update(t, healthy, lever_demand, self.aircraft.on_ground)
        if failsafe.events:
            for ev in failsafe.pop_events():
                self._emit(ev)
        for ev in link.pop_events():
            self._emit(ev)
        return demand

    def _physics(self, loop: _Loop, demand_W: float) -> None:
        """The powertrain and JSBSim at their rate, up to the next exchange."""
        ac, pt, sens = self.aircraft, self.powertrain, loop.sensors
        jsb_Hz = loop.jsb_Hz
        dt_jsb = 1.0 / jsb_Hz
        tick = loop.tick = loop.tick + loop.exchange_ticks
        due = int(tick * jsb_Hz // TICK_HZ)
        for _ in range(due - loop.jsb_due):
            pt.step(dt_jsb, demand_W, sens.tas_m_s, sens.on_ground, sens.air_density_kg_m3)
            shaft = pt.power_shaft_W
            if shaft >= 0.0:
                ac.step(shaft, 0.0)
            else:
                ac.step(0.0, -shaft)
        loop.jsb_due = due
        loop.step += 1

    def _after_step(self, loop: _Loop, t: float) -> None:
        """Statistics, the aircraft state at its rate, phase events, recording, observer."""
        ac, rec = self.aircraft, self.recorder
        pt_state, scene = loop.pt_state, loop.scene
        lever_state, intent = loop.lever_state, loop.intent
        loop.stats.add(pt_state, scene, lever_state)
        due = int(loop.tick * AIRCRAFT_HZ // TICK_HZ)
        if due != loop.ac_due:
            loop.ac_due = due
            loop.ac_seq += 1
            loop.ac_state = ac.state(t, seq=loop.ac_seq)
            if rec is not None:
                rec.write(self.keys.aircraft, t, loop.ac_state)
            if self.control is not None:
                self.control.aircraft.put(loop.ac_state, t_s=t)
        if self.control is not None and self.link is not None:  # the newest state, flown or not
            self.control.observe(t, loop.ac_state, pt_state, intent, self.link.newest_state, scene)
        if ac.phase != loop.phase:
            loop.phase = ac.phase
            self._event(t, "phase", loop.phase)
            loop.failures.phase_entered(loop.phase, t)
        if rec is not None:
            rec.write(self.keys.powertrain, t, pt_state)
            if intent is not None:
                rec.write(self.keys.intent, intent.t_s, intent)
            if scene is not None and scene is not loop.last_scene_obj:
                loop.last_scene_obj = scene
                content = scene_content(scene)
                if content != loop.last_scene:  # scenes as their content changes
                    rec.write(self.keys.scene, scene.t_s, scene)
                    loop.last_scene = content
            if lever_state is not None:
                # real time: the device's clock restarts with it; log time is the host's
                log_t = t if self.mode == "realtime" else lever_state.t_s
                rec.write(self.keys.state, log_t, lever_state)
            rec.maybe_flush()
        if self.observer is not None:
            self.observer(loop.step, t, loop.ac_state, pt_state, scene, lever_state)

    def _finished(self, t: float, time_up: bool) -> bool:
        ac = self.aircraft
        if ac.completed:
            self._event(t, "completed", ",".join(ac.phases_reached))
            return True
        if time_up:
            self._event(t, "time_limit", f"{self.max_time_s:g} s")
            return True
        return self.restart is not None

    # -- summary ------------------------------------------------------------------------------

    def _bus_summary(self, st: RunStats) -> dict[str, Any]:
        link = self.link
        the_bus = self.control.bus if self.control is not None else None
        if the_bus is None and link is not None:
            the_bus = link.bus
        n_events, pilot = len(self.events), self.pilot is not None
        if the_bus is None:
            return bus_summary(None, link, None, None, in_process_messages(
                self.keys, st.steps, pilot, self.t_s, n_events
            ))  # fmt: skip
        return bus_summary(the_bus.stats, link, self.pacer, self.lever_stats)

    def result(self, recording: str | None, interrupted: bool) -> MissionResult:
        st = self.stats or RunStats(self.sc.soc0_norm)
        ac = self.aircraft
        s = summary(
            st, self.powertrain, ac.completed, ac.phases_reached, self.t_s, self.wall_s,
            self.sc.exchange_ticks / TICK_HZ, self.sc.fuel0_kg, self._bus_summary(st), recording,
        )  # fmt: skip
        return MissionResult(s, self.events, recording, interrupted)
