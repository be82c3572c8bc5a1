"""The `cosim lever` process: the lever controller (cue logic + device) on the bus.

The only module of `lever` that talks to the bus. Two loops:

- lockstep: wait for the host's `LeverStep` request (host/step), run that one exchange step
  with the same `LeverController` the host runs in-process, answer with a `LeverReply`
  (lever/reply) carrying exactly the scene and state it returned; a repeated request is
  answered from the cache; a request for step 0 (a new run) restarts the controller from its
  initial state, so every run starts as an in-process run does. The device advances only on
  requests, so the result does not depend on the wall clock.
- real time: paced by the wall clock at the exchange rate (busy-wait + sleep, `Pacer`); each
  step uses the newest request as a latest value and publishes the scene and the state.
  The simulated device follows the host's run clock: while the host is there it advances only
  as far as the host's newest request plus one exchange period (`HostClock`), so when the
  host pauses (or stalls) the device holds, republishing its state with the same time, and
  its states carry the host's simulation time (no clock of its own to drift off during a
  pause). With no host yet, or a lost one, the device runs on the wall clock x speed.

Either way the node publishes lever/scene and lever/state for observers, and holds the
liveliness token alive/lever (with a simulated device also alive/device and the lever/info
queryable: it is the reference device of docs/lever-protocol.md).

Losing the host (its liveliness token gone, or in real time no request for `host_timeout_s`)
fades the patterns to neutral. Lockstep: the device gets no scene (`set_scene(None)`) and
runs on the wall clock, so the pattern force is gone within 100 ms. Real time: the node
sends the neutral scene (every pattern off) once and then no more, so the device ramps the
patterns out at once and its scene watchdog fades what is left within 100 ms of that scene
(docs/lever-protocol.md). With `--device external` the node runs the cue logic
only and sends the scenes to the external device.
"""

from __future__ import annotations

import logging
import resource
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from cosim.bus import READ_MAX, Bus
from cosim.bus.pacing import (
    REALTIME_SPIN_NORM,
    Pacer,
    raise_priority,
    refresh_other_threads,
    restore_priority,
)
from cosim.contracts.clock import TICK_HZ
from cosim.contracts.errors import UserError, require
from cosim.contracts.messages import (
    Command,
    HapticScene,
    LeverReply,
    LeverState,
    LeverStep,
)
from cosim.contracts.spec import LeverControllerSpec
from cosim.contracts.units import STROKE_M
from lever.controller import LeverController, build, build_cues, build_device
from lever.cues import CueLogic
from lever.device import SimLever
from lever.protocol_device import ProtocolDevice, sim_info

log = logging.getLogger("cosim.lever")

NodeMode = Literal["lockstep", "realtime"]
DeviceKind = Literal["sim", "external"]


@dataclass(frozen=True, slots=True)
class NodeParams:
    mode: NodeMode = "lockstep"
    device: DeviceKind = "sim"
    spec: LeverControllerSpec = field(default_factory=LeverControllerSpec)
    """What the controller is built from (lever.controller.build): the host sends its own."""
    speed: float = 1.0
    """Real time: wall-clock pacing factor (2 = twice as fast as real time)."""
    rt_priority: bool = True
    """Real time: run the paced loop in the SCHED_RR class where allowed (cosim.bus.pacing.raise_priority)."""
    host_timeout_s: float = 0.05
    """Real time: no fresh request for this long = host lost: the neutral scene, then no more
    scenes (the device's watchdog covers the rest). Assumption: 5 exchange periods, long
    enough to ride out a scheduling stall of the host."""

    def __post_init__(self) -> None:
        require(self.mode in ("lockstep", "realtime"), "mode", self.mode, "lockstep or realtime")
        require(self.device in ("sim", "external"), "device", self.device, "sim or external")
        x0 = self.spec.position0_m
        require(0.0 <= x0 <= STROKE_M, "position0_m", x0, f"in [0, {STROKE_M:g}] m")
        n = self.spec.exchange_ticks
        require(1 <= n <= TICK_HZ, "exchange_ticks", n, f"an integer in [1, {TICK_HZ}]")
        require(0.01 <= self.speed <= 1000.0, "speed", self.speed, "in [0.01, 1000]")
        require(
            0.0 < self.host_timeout_s <= 1.0, "host_timeout_s", self.host_timeout_s, "in (0, 1] s"
        )
        if self.device == "external" and self.mode == "lockstep":
            raise UserError(
                "--device external runs in real time only (a physical lever cannot wait for the "
                "host): use --mode realtime"
            )


class SpeedClock:
    """Simulated seconds on the wall clock at a speed factor that may change: t = t0 + (wall -
    wall0) x speed, re-anchored at each change (a product `monotonic() * speed` would jump)."""

    def __init__(self, speed: float = 1.0, wall: Callable[[], float] = time.monotonic) -> None:
        self._wall = wall  # the wall clock, injectable for tests
        self._anchor = (0.0, wall(), float(speed))

    @property
    def speed(self) -> float:
        return self._anchor[2]

    def __call__(self) -> float:
        t0, wall0, speed = self._anchor  # one tuple: read whole by any thread
        return t0 + (self._wall() - wall0) * speed

    def set_speed(self, speed: float) -> None:
        t0, wall0, old = self._anchor
        now = self._wall()
        self._anchor = (t0 + (now - wall0) * old, now, float(speed))


def warm_up(params: NodeParams, device_factory: Callable[[], SimLever] | None = None) -> None:
    """Load (or compile) the 10 kHz kernel on a throw-away simulated device: one exchange.
    `cosim lever` calls it while it looks for a second controller on the bus; LeverNode again
    (then one exchange of a kernel already loaded)."""
    if params.device == "sim":
        factory = device_factory or (lambda: build_device(params.spec))
        build(params.spec, factory()).exchange(0, 0.0, None, None, True)


class LeverNode:
    """The lever controller process's body; `run(stop)` until `stop` is set.

    `device_factory()` builds a fresh simulated device; the default builds the spec's
    (lever.controller.build_device), and lockstep wraps it with the spec's cue logic in a
    LeverController exactly as the host does in-process (lever.controller.build). In real time the simulated device
    runs behind the lever protocol (lever.protocol_device.ProtocolDevice, stepped by this
    node's paced loop) and this node is its cue logic, as it is for an external device.
    """

    def __init__(
        self,
        bus: Bus,
        params: NodeParams | None = None,
        device_factory: Callable[[], SimLever] | None = None,
    ) -> None:
        self.bus = bus
        self.p = params or NodeParams()
        k = bus.keys
        self._device_factory = device_factory or (lambda: build_device(self.p.spec))
        self._dt_s = self.p.spec.exchange_ticks / TICK_HZ
        self.ctrl: LeverController | None = None
        self.cues: CueLogic | None = None
        self.protocol_device: Any = None
        self.steps = 0
        self.free_steps = 0
        self.resets = 0
        self.host_lost_count = 0
        self.host_seen = False
        self._host_alive = threading.Event()
        self._host_lost = threading.Event()
        """Set while a host seen before is gone (lockstep: wakes the free-running fade)."""
        self._intent_m: float | None = None
        self._last_step: int | None = None
        self._cached: LeverReply | None = None
        self._free_t_s = 0.0
        self._free_since_reset = False
        self._faded = False
        self.pacer: Pacer | None = None
        self.clock = SpeedClock(self.p.speed)
        """Real time: the simulated clock of the device's scene watchdog."""
        self.speed_changes = 0
        self._device_run_s = 0.0
        """Real time: simulated seconds the device has advanced (never jumps)."""
        self.held_steps = 0
        """Real time: loop steps the device held (the host paused or stalled)."""
        self.clock_jumps = 0
        """Real time: times the device's clock was set to the host's (a new run, a long lag)."""
        self._held_wall_s = -1.0
        self.priority = ""
        """Real time: the scheduling class the paced loop got (cosim.bus.pacing.raise_priority)."""
        # not express: batched with the device's state put right after (one write, not two)
        self._scene = bus.publisher(k.scene, HapticScene, express=False)
        self.host_watch = bus.watch("host", on_change=self._on_host)
        # before announcing this node, so the first exchange is as fast as the others
        warm_up(self.p, self._device_factory)
        if self.p.mode == "lockstep":
            device = self._device_factory()
            self.ctrl = build(self.p.spec, device)
            self._reply = bus.publisher(k.reply, LeverReply, reliable=True)
            # for observers only, put after the reply: not express (one batch for the two)
            self._scene = bus.publisher(k.scene, HapticScene, observers_only=True, express=False)
            self._state = bus.publisher(k.state, LeverState, observers_only=True, express=False)
            # answered on Zenoh's network thread (direct): no thread hand-off a step
            self._work = threading.Lock()
            self._requests = bus.on_message(k.step, LeverStep, self._on_request, direct=True)
            info = sim_info(device, state_rate_Hz=TICK_HZ / self.p.spec.exchange_ticks)
            self._queryable = bus.queryable(k.info, lambda: info)
            bus.token("device")
        else:
            self.cues = build_cues(self.p.spec)
            # read by the paced loop itself, not a callback thread (docs/bus.md, the readers); a
            # simulated device's states pass to it directly (not Zenoh's local delivery)
            self._reqs = bus.poller(k.step, LeverStep, 4096)
            ext = self.p.device != "sim"
            self._dev_states = bus.poller(k.state, LeverState, 4096) if ext else None
            # the run's speed factor follows the host's (the web view's speed choice, cmd/speed)
            self._speed_new: float | None = None
            self._speed_cmds = bus.on_message(k.cmd("speed"), Command, self._on_speed)
            if self.p.device == "sim":
                sim = self._device_factory()
                # its scene watchdog on the device's own run time (held while the host is paused)
                self.protocol_device = ProtocolDevice(
                    bus,
                    sim,
                    sim_info(sim),
                    clock=lambda: self._device_run_s,
                    remote_scenes_only=True,
                )
        bus.token("lever")

    def _new_controller(self) -> LeverController:
        return build(self.p.spec, self._device_factory())

    # ------------------------------------------------------------------------------ host

    def _on_host(self, key: str, alive: bool) -> None:
        if alive:
            self.host_seen = True
            self._host_lost.clear()
            self._host_alive.set()
        elif not self.host_watch.alive():
            self._host_alive.clear()
            if self.host_seen:  # (never set before a host came: the loop would spin)
                self._host_lost.set()
            self.host_lost_count += 1
            log.warning("lost the host (%s): fading the lever to neutral", key)

    def _on_speed(self, cmd: Command, key: str) -> None:
        """cmd/speed (real time): the host's new speed factor, as the host checks it."""
        try:
            speed = float(cmd.value)
        except ValueError:
            speed = float("nan")
        if not 0.01 <= speed <= 1000.0:
            self.bus.stats.rejected(key, f"speed {cmd.value!r}: not in [0.01, 1000]")
            return
        self._speed_new = speed

    @property
    def speed(self) -> float:
        return self.clock.speed

    # ------------------------------------------------------------------------- the loops

    def run(self, stop: threading.Event, duration_s: float | None = None) -> dict[str, Any]:
        """Serve until `stop` is set (or `duration_s`), then stop reading the bus and return
        the counts (`stats()`). Once a node: its readers are undeclared at the end."""
        t_end = None if duration_s is None else time.monotonic() + duration_s

        def done() -> bool:
            return stop.is_set() or (t_end is not None and time.monotonic() >= t_end)

        if self.p.mode == "lockstep":
            self._run_lockstep(done)
        else:
            self._run_realtime(done)
        # the counts hold every message that arrived before the stop: each reader's callback
        # thread finishes its queue (a key read on another thread than the host's request,
        # cmd/speed say, can still hold messages put before it). The node stops reading
        # here, so it runs once. 1 s: `cosim run` gives its lever 2 s to stop and report.
        if not self.bus.finish_readers(1.0):
            log.warning("a bus reader was still busy 1 s after the stop: its counts may be short")
        return self.stats()

    def _run_lockstep(self, done: Callable[[], bool]) -> None:
        free = Pacer(self._dt_s)
        freerunning = False
        while not done():
            if self.host_seen and not self._host_alive.is_set():
                # the host is gone: no more requests will come; fade on the wall clock
                if not freerunning:
                    freerunning = True
                    free.reset()
                free.wait()
                with self._work:
                    self._free_step()
            else:
                # the requests are answered on Zenoh's thread: this one only waits for the
                # host's loss (or the stop, looked at every 50 ms), instead of waking every 5 ms
                freerunning = False
                self._host_lost.wait(0.05)

    def _on_request(self, req: LeverStep, key: str) -> None:
        with self._work:
            self._answer(req)

    def _answer(self, req: LeverStep) -> None:
        assert self.ctrl is not None
        if self._cached is not None and req.step == self._last_step:
            self._reply.put(self._cached, t_s=req.t_s)
            return
        last = self._last_step
        advanced = last is not None or self._free_since_reset
        if advanced and (req.step == 0 or (last is not None and req.step < last)):
            # a new run (or a restarted host): start from the initial state, as in-process;
            # free-running steps count too (a host lost before its first request, then back)
            self.ctrl = self._new_controller()
            self.resets += 1
            self._free_since_reset = False
        scene, state = self.ctrl.exchange(
            req.step, req.t_s, req.powertrain, req.intent, req.cues_on
        )
        if req.intent is not None:
            self._intent_m = req.intent.position_m
        reply = LeverReply(step=req.step, scene=scene, state=state)
        self._cached = self._reply.put(reply, t_s=req.t_s)
        self._last_step = req.step
        self._free_t_s = state.t_s
        self._faded = False
        self.steps += 1
        self._scene.put(scene)
        if self._state is not None:
            self._state.put(state)

    def _free_step(self) -> None:
        """One exchange step with no host: no scene (fade to neutral), the hand where it was."""
        assert self.ctrl is not None
        dev = self.ctrl.device
        if not self._faded:
            dev.set_scene(None)  # once: the device fades to neutral on its own clock
            self._faded = True
        intent_m = self._intent_m if self._intent_m is not None else self.ctrl.last_state.position_m
        dev.advance(self.p.spec.exchange_ticks, intent_m)
        self._free_t_s += self._dt_s
        self.free_steps += 1
        self._free_since_reset = True
        state = dev.state(t_s=self._free_t_s, seq=0, step=-1)
        self.ctrl.last_state = state
        if self._state is not None:
            self._state.put(state)

    def _run_realtime(self, done: Callable[[], bool]) -> None:
        """One thread paces both the cue logic (every exchange) and the simulated device (every
        state period): two busy-waiting threads in one process would fight for the GIL."""
        dev = self.protocol_device
        if dev is not None:
            period1_s = dev.ticks_per_step / TICK_HZ  # at speed 1
            cue_every = max(1, round(self.p.spec.exchange_ticks / dev.ticks_per_step))
        else:
            period1_s = self._dt_s
            cue_every = 1
        self.priority = raise_priority(realtime=self.p.rt_priority, others_rr=self.p.rt_priority)
        self.pacer = pacer = Pacer(period1_s / self.speed, spin_norm=REALTIME_SPIN_NORM)
        # slower than real time, the host's requests come further apart: the same number of
        # missed exchanges means a longer wait
        host_timeout_s = self.p.host_timeout_s / min(self.speed, 1.0)
        i = 0
        try:
            while not done():
                pacer.wait()
                if self._speed_new is not None:
                    speed, self._speed_new = self._speed_new, None
                    if speed != self.speed:
                        self.clock.set_speed(speed)
                        pacer.set_period(period1_s / speed)
                        host_timeout_s = self.p.host_timeout_s / min(speed, 1.0)
                        self.speed_changes += 1
                        log.info("speed factor %g (cmd/speed)", speed)
                if i % cue_every == 0:
                    self._reqs.latest(READ_MAX)
                    req = self._reqs.last
                    age = self._reqs.age_s()
                    host_ok = (
                        req is not None
                        and age is not None
                        and age <= host_timeout_s
                        and self._host_alive.is_set()
                    )
                    self._external_step(req if host_ok else None)
                if dev is not None:
                    self._device_step(dev)
                i += 1
                if self.priority == "rr" and i % 200 == 0:
                    refresh_other_threads()  # Zenoh's threads for peers that joined since
        finally:
            restore_priority()
            if dev is not None:
                dev.close()

    _HOLD_REPUBLISH_S = 0.02
    """While held, the device's state is published again this often (wall clock): the host's
    link takes a state older than 0.1 s for a lost lever."""
    _JUMP_S = 0.25
    """The device's clock is set to the host's when they differ by more than this (a new run,
    or a device that could not keep up); smaller differences are stepped out."""

    def _device_step(self, dev: Any) -> None:
        """Advance the simulated device as far as the host's run clock allows (see `HostClock`
        in the module docstring), or on the wall clock when there is no host."""
        dt_dev_s = dev.ticks_per_step / TICK_HZ
        if not (self.host_seen and self._host_alive.is_set()):
            dev.step()  # no host yet, or lost: the device's own clock (wall x speed)
            self._device_run_s += dt_dev_s
            return
        self._reqs.latest(READ_MAX)
        req, age = self._reqs.last, self._reqs.age_s()
        # the host's clock: its newest request run on at the speed, at most one exchange on
        # (what the host simulates up to before its next request), half an exchange ahead:
        # the request and the state each take a little while in transit, and the state the
        # host reads at its exchange should be of that time (measured at x1: lever stamps
        # -15..-20 ms from the host's without the lead)
        lead = 0.5 * self._dt_s
        host_t_s = (
            0.0
            if req is None or age is None
            else req.t_s + min(age * self.speed + lead, self._dt_s + lead)
        )
        target = round(host_t_s * TICK_HZ)
        if abs(target - dev.tick) > self._JUMP_S * TICK_HZ:
            dev.tick = target - target % dev.ticks_per_step
            self.clock_jumps += 1
        n = 0
        while dev.tick + dev.ticks_per_step <= target and n < 4:  # catch up a little at a time
            dev.step()
            self._device_run_s += dt_dev_s
            n += 1
        if n == 0:
            self.held_steps += 1
            now = time.monotonic()
            if now - self._held_wall_s >= self._HOLD_REPUBLISH_S:
                dev.hold()
                self._held_wall_s = now
        else:
            self._held_wall_s = time.monotonic()

    def _external_step(self, req: LeverStep | None) -> None:
        """Cue logic: a scene for the device from the host's newest request and the device's
        reported position, labelled with the request's time.

        Without a fresh request (the host is gone or stalled) the node sends the neutral scene
        (every pattern off) once and then nothing: the device ramps the levels down at once
        (the simulated lever: 200 N/s, a 14 N return force is gone in 70 ms), and its scene
        watchdog fades whatever is left within 100 ms of that last scene
        (docs/lever-protocol.md).
        """
        assert self.cues is not None
        if self._dev_states is not None:
            self._dev_states.latest(READ_MAX)
            dev_state = self._dev_states.last
        else:
            dev_state = self.protocol_device.last_state
        if req is None or dev_state is None:
            if req is None and self.protocol_device is not None and self._host_alive.is_set():
                return  # the host paused (or stalled): the simulated device holds with it
            if self.host_seen and req is None:
                if not self._faded:
                    self._put_scene(HapticScene(t_s=self._free_t_s))
                    self._faded = True
                self.free_steps += 1
            return
        scene = self.cues.scene(req.powertrain, dev_state.position_m, req.cues_on)
        self._put_scene(scene, req.t_s)
        self._free_t_s = req.t_s
        self._faded = False
        self.steps += 1

    def _put_scene(self, scene: HapticScene, t_s: float | None = None) -> None:
        """Publish a scene on lever/scene; the simulated device here takes it as sent."""
        sent = self._scene.put(scene, t_s=t_s)
        if self.protocol_device is not None:
            self.protocol_device.take_scene(sent)

    def stats(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "mode": self.p.mode,
            "device": self.p.device,
            "steps": self.steps,
            "free_steps": self.free_steps,
            "resets": self.resets,
            "host_lost_count": self.host_lost_count,
            "host_alive": self._host_alive.is_set(),
            "speed": self.speed,
            "speed_changes": self.speed_changes,
            "held_steps": self.held_steps,
            "clock_jumps": self.clock_jumps,
            "priority": self.priority,
            "bus": self.bus.stats.snapshot(),
            "peak_rss_MiB": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
        }
        if self.pacer is not None:
            out["pacing"] = self.pacer.stats()
        if self.protocol_device is not None:
            out["device_stats"] = self.protocol_device.stats()
        return out
