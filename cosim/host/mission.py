"""The host loop: a mission scenario flown by the aircraft, the powertrain and the lever.

Time is integer ticks of 10 kHz (cosim/contracts/clock.py). Every exchange step (100 ticks at 100 Hz):

1. due failure injections and repairs are applied to the powertrain;
2. the pilot gives the hand's intended lever position;
3. the lever link runs one exchange (cue logic -> scene -> 10 kHz device -> lever state);
4. the lever position becomes the power demand (lever/mapping.py), through the fail-safe
   (cosim/host/failsafe.py) when the lever is lost;
5. the powertrain and JSBSim step at 120 Hz on the tick grid up to the next exchange; the
   delivered shaft power drives the propeller (positive) or is regeneration drag (negative);
6. states go to the observer and the recorder.

The lever link is `InProcessLink` (no bus: the controller is called directly), `LockstepLink`
or `RealtimeLink` (cosim/host/links.py: `cosim lever` in a subprocess on loopback). This module
imports no bus code unless a bus mode is asked for.
"""

from __future__ import annotations

import math
import os
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from cosim.contracts.clock import TICK_HZ, steps_due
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
from cosim.contracts.spec import encode_spec
from cosim.host import processes
from cosim.host.lever_link import InProcessLink, LeverLink, lever_spec, make_controller
from cosim.host.pilots import Pilot, ScriptedPilot
from cosim.host.scenario import Scenario, load_scenario
from lever.cues import CUE_RULES, CueParams
from lever.mapping import PowerLeverMap

MODES = ("in-process", "lockstep", "realtime")
FLOW_CASES = ("a", "b", "c", "d", "e", "f")
AIRCRAFT_HZ = 30.0
"""Rate of host/aircraft (the bus rate of AircraftState)."""

Observer = Callable[
    [int, float, AircraftState, PowertrainState, HapticScene | None, LeverState | None], None
]


@dataclass
class MissionResult:
    summary: dict[str, Any]
    """The object `cosim run --json` prints."""
    events: list[Event] = field(default_factory=list)
    recording: str | None = None
    interrupted: bool = False


class _Stats:
    """What the summary needs, accumulated every exchange step with as little work as possible."""

    def __init__(self, soc0: float) -> None:
        self.flow_steps = dict.fromkeys(FLOW_CASES, 0)
        self.cue_steps = dict.fromkeys(CUE_RULES, 0)
        self.soc_start = soc0
        self.soc_min = soc0
        self.err2_sum = 0.0
        self.err_n = 0
        self.steps = 0


def scene_content(scene: HapticScene) -> tuple:
    """What a scene renders and says, without its seq and time: the lever in real time stamps
    every scene it sends anew, so the recording compares this (in every mode)."""
    return (scene.friction, scene.bumps, scene.graininess, scene.return_force, scene.cues)


def run_mission(
    scenario: Scenario | str | os.PathLike | None = None,
    mode: str = "in-process",
    pilot: Pilot | None = None,
    record: str | os.PathLike | None = None,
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
    quiet: bool = True,
    listen: str | None = None,
    connect: tuple[str, ...] = (),
    lease_ms: int | None = None,
    zenoh_config: str | None = None,
) -> MissionResult:
    """Fly `scenario` (a Scenario, a file, a built-in name, None = the default mission).

    mode: "in-process" (fastest, no bus), "lockstep" or "realtime" (the lever controller in a
    `cosim lever` subprocess on loopback; realtime is paced by the wall clock x `speed`).
    pilot: who moves the lever (default: the scenario's scripted pilot; None for a web or
    external pilot). record: MCAP path. observer(step, t_s, aircraft, powertrain, scene,
    lever) is called every exchange step. `link` replaces the lever link (tests, experiments;
    run_mission closes it at the end).
    `on_start(info)` gets the web URL and the ports once everything is up. `listen` is the
    host's Zenoh endpoint in the bus modes (default: tcp/127.0.0.1:7447 in real time when it
    is free, else any free loopback port). `connect` (endpoints of other machines' peers or a
    router), `lease_ms` (the link lease, also given to the lever controller) and
    `zenoh_config` (a Zenoh JSON5 file as the base) complete the host's bus configuration
    (cosim.bus.BusConfig).
    """
    if mode not in MODES:
        raise UserError(f"unknown mode {mode!r}: one of {', '.join(MODES)}")
    if not (isinstance(speed, int | float) and math.isfinite(speed) and 0.01 <= speed <= 1000):
        raise UserError(f"speed {speed!r}: must be in [0.01, 1000]")
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    lever_map = lever_map or PowerLeverMap()
    own_pilot = pilot is None
    if pilot is None and scenario.pilot == "scripted":
        pilot = ScriptedPilot.from_scenario(scenario, lever_map)
    if scenario.pilot == "external" and mode != "realtime" and link is None:
        raise UserError(
            f"scenario {scenario.source}: lever.pilot = 'external' (a real lever on the bus) "
            "runs in real time only: use --mode realtime"
        )
    if pilot is None and mode == "in-process" and link is None:
        raise UserError(
            f"scenario {scenario.source}: lever.pilot = {scenario.pilot!r} needs a person or a "
            "device on the bus: use --mode realtime"
        )
    host = _Host(scenario, mode, pilot, lever_map, cue_params, speed, max_time_s, run_id, observer)
    host.own_pilot = own_pilot
    procs: list[subprocess.Popen] = []
    recorder = None
    interrupted = False
    try:
        if link is None:
            host.bus_options = {
                "connect": tuple(connect),
                "lease_ms": lease_ms,
                "config_file": zenoh_config,
            }
            link = host.open_link(mode, web, web_port, procs, quiet, listen)
        host.link = link
        if record is not None:
            from cosim.host.recording import Recorder

            recorder = Recorder(
                record,
                metadata={
                    "scenario": scenario.name,
                    "source": scenario.source,
                    "mode": mode,
                    "seed": str(scenario.seed),
                },
            )
            host.recorder = recorder
        if on_start is not None:
            on_start(host.info)
        host.run()
        while host.restart is not None:  # the web view's reset / scenario choice
            host.reset(host.restart)
            host.run()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        try:
            if link is not None:
                link.close()
        finally:
            for p in procs:
                processes.stop(p)
            if host.bus is not None:
                host.bus.close()
            if recorder is not None:
                recorder.close()
    summary = host.summary(str(record) if record is not None else None)
    result = MissionResult(summary, host.events, summary["recording"], interrupted)
    if interrupted:
        raise MissionInterrupted(result)
    return result


class MissionInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a run: the recording is closed; `.result` has the summary so far."""

    def __init__(self, result: MissionResult) -> None:
        super().__init__("interrupted")
        self.result = result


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
        from aircraft.model import Aircraft
        from powertrain.model import Powertrain

        self.sc = scenario
        self.mode = mode
        self.pilot = pilot
        self.map = lever_map
        self.cue_params = cue_params
        self.speed = speed
        self.max_time_s = scenario.max_time_s if max_time_s is None else max_time_s
        self.keys = keys(run_id)
        self.run_id = run_id
        self.observer = observer
        self.link: Any = None
        self.recorder: Any = None
        self.bus: Any = None
        self.info: dict[str, Any] = {"mode": mode}
        self.events: list[Event] = []
        self.cues_on = scenario.cues_on
        self.paused = False
        self.web_pilot = False
        self.stop_requested = False
        self.restart: Scenario | None = None
        self.own_pilot = False
        self.bus_options: dict[str, Any] = {}
        """connect, lease_ms, config_file of the host's BusConfig (run_mission's arguments)."""
        self.base_tick = 0
        """Ticks flown by earlier runs of this host (a reset continues the clock)."""
        self.end_tick = 0
        self.max_time_override = max_time_s
        self.aircraft = Aircraft(plan=scenario.flight_plan(), dt_s=1.0 / scenario.jsbsim_Hz)
        self.powertrain = Powertrain(soc0_norm=scenario.soc0_norm, fuel0_kg=scenario.fuel0_kg)
        self.wall_s = 0.0
        self.t_s = 0.0
        self.counts: dict[str, int] = {}

    def reset(self, scenario: Scenario) -> None:
        """Start over (the web view's reset or scenario choice): new aircraft and powertrain,
        the same link, bus, processes and recording; simulation time carries on."""
        from aircraft.model import Aircraft
        from powertrain.model import Powertrain

        self.sc = scenario
        self.restart = None
        self.paused = False
        self.cues_on = scenario.cues_on
        self.max_time_s = (
            scenario.max_time_s if self.max_time_override is None else self.max_time_override
        )
        self.aircraft = Aircraft(plan=scenario.flight_plan(), dt_s=1.0 / scenario.jsbsim_Hz)
        self.powertrain = Powertrain(soc0_norm=scenario.soc0_norm, fuel0_kg=scenario.fuel0_kg)
        if self.own_pilot:
            self.pilot = (
                ScriptedPilot.from_scenario(scenario, self.map)
                if scenario.pilot == "scripted"
                else None
            )
        self.base_tick = self.end_tick

    # -- links -------------------------------------------------------------------------------

    def open_link(self, mode, web, web_port, procs, quiet, listen=None) -> Any:
        if mode == "in-process":
            return InProcessLink(make_controller(self.sc, self.cue_params, self.map))
        from cosim.bus import DEFAULT_PORT, BusConfig, open_bus
        from cosim.host.links import LockstepLink, RealtimeLink

        # real time listens on the well-known port when it is free, so that `cosim web` or a
        # real lever started by hand finds the run; otherwise (a second run) any free port
        port = (
            DEFAULT_PORT
            if mode == "realtime" and processes.port_free(DEFAULT_PORT)
            else processes.free_port()
        )
        endpoint = listen or f"tcp/127.0.0.1:{port}"
        opts = self.bus_options
        try:
            self.bus = open_bus(BusConfig(run=self.run_id, listen=(endpoint,), **opts))
        except UserError:
            raise
        except Exception as exc:  # taken in the meantime: any free port
            if listen:
                raise UserError(f"--listen {listen}: cannot listen there ({exc})") from None
            endpoint = f"tcp/127.0.0.1:{processes.free_port()}"
            self.bus = open_bus(BusConfig(run=self.run_id, listen=(endpoint,), **opts))
        link = (
            LockstepLink(self.bus, publish_powertrain=True)
            if mode == "lockstep"
            else RealtimeLink(self.bus, publish_powertrain=True)
        )
        self.info.update(bus_endpoint=endpoint, run=self.run_id)
        # the lever controller: cue logic + the simulated device, or cue logic only (external)
        spec = lever_spec(self.sc, self.cue_params, self.map)
        cmd = [
            "lever",
            "--mode",
            mode,
            "--connect",
            endpoint,
            "--run",
            self.run_id,
            "--spec",
            encode_spec(spec),
        ]
        if mode == "realtime" and self.speed != 1.0:
            cmd += ["--speed", repr(self.speed)]
        if opts.get("lease_ms") is not None:
            cmd += ["--lease", str(opts["lease_ms"])]
        if self.sc.pilot == "external":
            cmd += ["--device", "external"]  # a real lever on the bus renders the scenes
        procs.append(processes.spawn(cmd, "the lever controller (cosim lever)", quiet))
        self.info["lever_pid"] = procs[-1].pid
        if web:
            wport = web_port or 8080
            if not processes.port_free(wport):
                link.close()
                raise UserError(
                    f"port {wport} is in use (another web view?): give --web-port or --no-web"
                )
            procs.append(
                processes.spawn(
                    ["web", "--connect", endpoint, "--run", self.run_id, "--port", str(wport)],
                    "the web view (cosim web)",
                    quiet,
                )
            )
            self.info["web_url"] = f"http://127.0.0.1:{wport}"
        lever_proc = procs[0]
        deadline = time.monotonic() + 60.0  # a cold start compiles the kernel: seconds
        while not link.wait_for_lever(0.25):
            if lever_proc.poll() is not None or time.monotonic() > deadline:
                err = processes.last_error_line(lever_proc) if lever_proc.poll() is not None else ""
                link.close()
                raise UserError(
                    f"the lever controller did not come up on {endpoint}"
                    + (f": {err}" if err else "")
                )
        self._bus_pub = {
            "aircraft": self.bus.publisher(
                self.bus.keys.aircraft, AircraftState, observers_only=True
            ),
            "events": self.bus.publisher(self.bus.keys.events, Event, reliable=True),
        }
        from cosim.contracts.messages import Command

        self._cmds = self.bus.subscriber(self.bus.keys.cmd_all, Command, queue_size=256)
        self._web_new: LeverIntent | None = None

        def on_intent(msg: LeverIntent, key: str) -> None:
            if msg.source == "web":
                self._web_new = msg

        self._intents = self.bus.subscriber(
            self.bus.keys.intent, LeverIntent, callback=on_intent, remote_only=True
        )
        return link

    # -- run control from the bus (the web view's buttons) ---------------------------------------

    def _commands(self, t_s: float) -> None:
        """Apply the Commands that arrived on cmd/* (fail, repair, cues, pause, resume, speed)."""
        from powertrain.model import FAILURES

        while True:
            c = self._cmds.get(timeout_s=0)
            if c is None:
                return
            name, value = c.name, c.value
            if self.recorder is not None:
                self.recorder.write(f"{self.bus.keys.prefix}/cmd/{name}", t_s, c)
            if name in ("fail", "repair") and value in FAILURES:
                if name == "fail":
                    self.powertrain.inject(value)
                    self._event(t_s, "failure", f"{value} (command)")
                else:
                    self.powertrain.repair(value)
                    self._event(t_s, "repair", f"{value} (command)")
            elif name == "cues" and value in ("on", "off"):
                self.cues_on = value == "on"
                self._event(t_s, "cues", value)
            elif name == "pause":
                self.paused = True
                self._event(t_s, "pause")
            elif name in ("resume", "start"):
                if self.paused:
                    self.paused = False
                    self._event(t_s, "resume")
            elif name in ("reset", "scenario"):
                try:
                    target = self.sc if name == "reset" or not value else load_scenario(value)
                except UserError as exc:
                    self._event(t_s, "command_rejected", f"{name} {value!r}: {exc}")
                    continue
                self.restart = target
                self._event(t_s, "reset", target.name)
            elif name == "speed" and self.mode == "realtime":
                try:
                    speed = float(value)
                except ValueError:
                    speed = float("nan")
                if 0.01 <= speed <= 1000:
                    self.speed = speed
                    self._event(t_s, "speed", value, speed)
                else:
                    self._event(t_s, "command_rejected", f"speed {value!r}")
            else:
                self._event(t_s, "command_rejected", f"{name} {value!r}".strip())

    def _web_intent(self, t_s: float) -> LeverIntent | None:
        """The web view's virtual lever: its first intent takes the lever from the pilot."""
        msg, self._web_new = self._web_new, None
        if msg is None:
            return None
        if not self.web_pilot:
            self.web_pilot = True
            self._event(t_s, "pilot", "web: the virtual lever has the lever")
        return msg

    # -- the loop ------------------------------------------------------------------------------

    def _failure_schedule(self) -> tuple[list[tuple[float, Any]], dict[str, list[Any]]]:
        timed = sorted(
            ((f.t_s, f) for f in self.sc.failures if f.t_s is not None), key=lambda x: x[0]
        )
        by_phase: dict[str, list[Any]] = {}
        for f in self.sc.failures:
            if f.phase is not None:
                by_phase.setdefault(f.phase, []).append(f)
        return timed, by_phase

    def _event(self, t_s: float, kind: str, detail: str = "", value: float = 0.0) -> None:
        ev = Event(t_s=t_s, kind=kind, detail=detail, value=value)
        self._emit(ev)

    def _emit(self, ev: Event) -> None:
        self.events.append(ev)
        if self.recorder is not None:
            self.recorder.write(self.keys.events, ev.t_s, ev)
        if self.bus is not None:
            self._bus_pub["events"].put(ev, t_s=ev.t_s)

    def _apply(self, t_s: float, f: Any) -> None:
        if f.action == "inject":
            self.powertrain.inject(f.failure)
            self._event(t_s, "failure", f.failure)
        else:
            self.powertrain.repair(f.failure)
            self._event(t_s, "repair", f.failure)

    def run(self) -> None:
        from cosim.host.failsafe import Failsafe

        sc = self.sc
        ac = self.aircraft
        sens = ac.sensors  # updated in place by every ac.step
        ap = ac.autopilot
        pt = self.powertrain
        link = self.link
        pilot = self.pilot
        lmap = self.map
        rec = self.recorder
        obs = self.observer
        keys = self.keys
        exch = sc.exchange_ticks
        jsb_Hz = sc.jsbsim_Hz
        dt_jsb = 1.0 / jsb_Hz
        max_tick = round(self.max_time_s * TICK_HZ)
        failsafe = Failsafe(initial_demand_W=lmap.demand_W(sc.lever_position0_m))
        timed, by_phase = self._failure_schedule()
        ti = 0
        phase = ac.phase
        phase_t0 = 0.0
        pending: list[tuple[float, Any]] = []
        base = self.base_tick
        t0 = base / TICK_HZ
        self._event(t0, "start", sc.name)  # the mode is in the recording's metadata
        self._event(t0, "phase", phase)

        pt_state = pt.state(t0, seq=0)
        ac_state = ac.state(t0, seq=0)
        st = self.stats = _Stats(pt_state.soc_norm)
        flow_steps = st.flow_steps
        cue_steps = st.cue_steps
        lever_state: LeverState | None = None
        intent = None
        cues_on = self.cues_on
        realtime = self.mode == "realtime"
        pacer = None
        if realtime:
            from cosim.bus.pacing import Pacer

            pacer = Pacer(exch / TICK_HZ / self.speed)
        bus_mode = self.bus is not None
        bus_ac = self._bus_pub["aircraft"] if bus_mode else None
        # the fail-safe only matters where the lever can be lost (over the bus, a given link)
        use_failsafe = bus_mode or not isinstance(link, InProcessLink)
        pop_link_events = getattr(link, "pop_events", None)
        pump = getattr(link, "pump", None)
        ac_seq = 0
        intent_seq = 0
        tick = 0
        step = 0
        jsb_due = 0
        ac_due = 0
        last_scene: tuple | None = None
        err2_sum = 0.0
        err_n = 0
        soc_min = st.soc_min
        next_fail_t = timed[0][0] if timed else math.inf
        self.pacer = pacer
        wall0 = time.perf_counter()
        try:
            while True:
                t = (base + tick) / TICK_HZ
                # 1. failures at given times (from this run's start), and into a phase
                if tick / TICK_HZ >= next_fail_t:
                    while ti < len(timed) and timed[ti][0] <= tick / TICK_HZ:
                        self._apply(t, timed[ti][1])
                        ti += 1
                    next_fail_t = timed[ti][0] if ti < len(timed) else math.inf
                if pending:
                    for item in [p for p in pending if p[0] <= t]:
                        self._apply(t, item[1])
                        pending.remove(item)
                # run control and the virtual lever (bus modes)
                if bus_mode:
                    self._commands(t)
                    cues_on = self.cues_on
                    web = self._web_intent(t)
                    if self.web_pilot:
                        pilot = None
                        intent = web if web is not None else intent
                    while self.paused and not self.stop_requested:
                        time.sleep(0.01)
                        self._commands(t)
                        if pump is not None:
                            pump()  # lockstep: read what waits on lever/reply
                        if not self.paused and pacer is not None:
                            pacer.reset()
                    if pacer is not None and pacer.period_s != exch / TICK_HZ / self.speed:
                        pacer.period_s = exch / TICK_HZ / self.speed
                        pacer.reset()
                # 2. the pilot
                if pilot is not None:
                    x = pilot.intent_m(t, ac_state, pt_state, lever_state)
                    intent_seq += 1
                    intent = LeverIntent(seq=intent_seq, t_s=t, position_m=x, source="pilot")
                # 3. the lever
                lever_state = link.exchange(step, t, pt_state, intent, cues_on)
                scene = link.last_scene
                # 4. demand (through the fail-safe)
                if use_failsafe:
                    healthy = lever_state is not None and getattr(link, "healthy", True)
                    lever_demand = lmap.demand_W(lever_state.position_m) if lever_state else None
                    demand = failsafe.update(t, healthy, lever_demand, ac.on_ground)
                    if failsafe.events:
                        for ev in failsafe.pop_events():
                            self._emit(ev)
                    if pop_link_events is not None:
                        for ev in pop_link_events():
                            self._emit(ev)
                else:
                    demand = lmap.demand_W(lever_state.position_m)
                # 5. powertrain and aircraft at their rate, up to the next exchange
                tick += exch
                due = int(tick * jsb_Hz // TICK_HZ)
                for _ in range(due - jsb_due):
                    pt.step(dt_jsb, demand, sens.tas_m_s, sens.on_ground)
                    shaft = pt.power_shaft_W
                    if shaft >= 0.0:
                        ac.step(shaft, 0.0)
                    else:
                        ac.step(0.0, -shaft)
                jsb_due = due
                step += 1
                t = (base + tick) / TICK_HZ
                pt_state = pt.state(t, seq=step)
                # 6. statistics, observers, recording
                fc = pt_state.flow_case
                if fc:
                    flow_steps[fc] += 1
                if scene is not None:
                    for c in scene.cues:
                        cue_steps[c] += 1
                if pt_state.soc_norm < soc_min:
                    soc_min = pt_state.soc_norm
                if lever_state is not None:
                    e = lever_state.force_ref_N - lever_state.force_meas_N
                    err2_sum += e * e
                    err_n += 1
                due = int(tick * AIRCRAFT_HZ // TICK_HZ)
                if due != ac_due:
                    ac_due = due
                    ac_seq += 1
                    ac_state = ac.state(t, seq=ac_seq)
                    if rec is not None:
                        rec.write(keys.aircraft, t, ac_state)
                    if bus_ac is not None:
                        bus_ac.put(ac_state, t_s=t)
                if ap.phase.kind != phase:
                    phase = ap.phase.kind
                    phase_t0 = t
                    self._event(t, "phase", phase)
                    for f in by_phase.get(phase, ()):
                        pending.append((phase_t0 + f.after_s, f))
                if rec is not None:
                    rec.write(keys.powertrain, t, pt_state)
                    if intent is not None:
                        rec.write(keys.intent, intent.t_s, intent)
                    if scene is not None:
                        content = scene_content(scene)
                        if content != last_scene:  # scenes as their content changes
                            rec.write(keys.scene, scene.t_s, scene)
                            last_scene = content
                    if lever_state is not None:
                        rec.write(keys.state, lever_state.t_s, lever_state)
                    rec.maybe_flush()
                if obs is not None:
                    obs(step, t, ac_state, pt_state, scene, lever_state)
                if ap.completed:
                    self._event(t, "completed", ",".join(ac.phases_reached))
                    break
                if tick >= max_tick:
                    self._event(t, "time_limit", f"{self.max_time_s:g} s")
                    break
                if self.restart is not None:
                    break
                if pacer is not None:
                    pacer.wait()
        finally:
            st.steps = step
            st.soc_min = soc_min
            st.err2_sum = err2_sum
            st.err_n = err_n
            self.t_s = tick / TICK_HZ
            self.end_tick = base + tick
            self.wall_s = time.perf_counter() - wall0

    # -- summary ------------------------------------------------------------------------------

    def summary(self, recording: str | None) -> dict[str, Any]:
        st = getattr(self, "stats", None) or _Stats(self.sc.soc0_norm)
        dt = self.sc.exchange_ticks / TICK_HZ
        pt_state = self.powertrain.state(self.t_s)
        audit = _audit_error(self.powertrain)
        the_bus = self.bus if self.bus is not None else getattr(self.link, "bus", None)
        if the_bus is not None:
            snap = the_bus.stats.snapshot()
            bus = {
                "messages": snap,
                "rejections": the_bus.stats.rejected_total(),
                "peer_losses": getattr(self.link, "lost_count", 0),
            }
            if hasattr(self.link, "stats"):
                bus["link"] = self.link.stats()
            pacer = getattr(self, "pacer", None)
            if pacer is not None:
                bus["pacing"] = pacer.stats()
        else:
            # no bus: the messages the components exchanged directly, in the bus's shape
            n = st.steps
            counts = {
                self.keys.powertrain: n,
                self.keys.intent: n if self.pilot is not None else 0,
                self.keys.scene: n,
                self.keys.state: n,
                self.keys.aircraft: steps_due(round(self.t_s * TICK_HZ), AIRCRAFT_HZ),
                self.keys.events: len(self.events),
            }
            messages = {
                "published": sum(counts.values()),
                "received": sum(counts.values()),
                "rejected": 0,
                "keys": {
                    k: {"published": c, "received": c, "rejected": 0} for k, c in counts.items()
                },
            }
            bus = {"messages": messages, "rejections": 0, "peer_losses": 0}
        return {
            "completed": bool(self.aircraft.completed),
            "phases_reached": list(self.aircraft.phases_reached),
            "sim_time_s": round(self.t_s, 4),
            "wall_time_s": round(self.wall_s, 3),
            "soc_start": round(st.soc_start, 6),
            "soc_end": round(pt_state.soc_norm, 6),
            "soc_min": round(min(st.soc_min, pt_state.soc_norm), 6),
            "fuel_used_kg": round(self.sc.fuel0_kg - pt_state.fuel_kg, 6),
            "energy_balance_error_norm": audit,
            "time_in_flow_case_s": {k: round(v * dt, 3) for k, v in st.flow_steps.items()},
            "time_in_cue_s": {k: round(v * dt, 3) for k, v in st.cue_steps.items()},
            "force_rms_error_N": round(math.sqrt(st.err2_sum / st.err_n), 6) if st.err_n else 0.0,
            "bus": bus,
            "recording": recording,
        }


def _audit_error(powertrain: Any) -> float:
    """The powertrain's energy audit residual over the energy that went through it."""
    try:
        a = powertrain.audit()
    except Exception:
        return float("nan")
    for name in ("residual_rel", "error_norm", "residual_norm"):
        v = getattr(a, name, None) if not isinstance(a, dict) else a.get(name)
        if v is not None:
            return abs(float(v))
    return float("nan")
