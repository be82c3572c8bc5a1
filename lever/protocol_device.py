"""A lever device object behind the lever protocol on the bus: the device side of it.

`ProtocolDevice(bus, device, info)` wraps any object with the SimLever interface
(`set_scene(scene | None)`, `advance(n_ticks, intent_m)`, `state(t_s=, seq=, step=) -> LeverState`)
and makes it a device as docs/lever-protocol.md describes:

  - subscribes `lever/scene`: each HapticScene is decoded (cosim.bus), then checked against
    the device's info (`scene_problems`); an invalid scene is counted with its reason and is
    not a scene (it does not feed the watchdog);
  - clamps each pattern's force magnitude to the force limit (`limit_scene`);
  - subscribes `lever/intent` (the simulated hand's intended position; a real lever has a real
    hand and ignores it);
  - runs the device in real time at `state_rate_Hz`, each step `TICK_HZ / state_rate_Hz` ticks
    of the 10 kHz kernel, and publishes `lever/state` after each step;
  - a scene watchdog on the wall clock: no valid scene for `info.scene_timeout_s` ->
    `set_scene(None)`, which fades the patterns to neutral (the device's own watchdog does the
    same on its simulated clock; this one also covers a stalled process);
  - answers `lever/info` with `info` and, from its first state on, holds the liveliness
    token `alive/device` (alive = ready: publishing states and taking scenes).

It is the reference implementation of the protocol (`cosim check-lever` passes it) and what
`cosim lever --device sim` runs for the simulated device. `python -m lever.protocol_device`
runs it on its own.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

import msgspec

from cosim import bus as busmod
from cosim.bus import Bus
from cosim.bus.pacing import Pacer, PriorityLease
from cosim.contracts.clock import TICK_HZ
from cosim.contracts.errors import ParameterError, UserError, require
from cosim.contracts.messages import DeviceInfo, HapticScene, LeverIntent, LeverState
from cosim.contracts.scene_bounds import bound_problems
from lever.device import SimLever
from lever.faults import SCENE_TIMEOUT
from lever.human import HANDS

DEFAULT_STATE_RATE_HZ = 200.0
"""State rate of the simulated device (the protocol allows 100-1000 Hz; 200 Hz = 50 ticks)."""


class LeverDevice(Protocol):
    def set_scene(self, scene: HapticScene | None) -> None: ...
    def advance(self, n_ticks: int, intent_m: float) -> None: ...
    def state(self, t_s: float = ..., seq: int = ..., step: int = ...) -> LeverState: ...


def scene_problems(scene: HapticScene, info: DeviceInfo) -> str:
    """Why `scene` is not one this device accepts ("" if it is acceptable).

    Structure and types are checked by decoding (cosim.contracts.messages.decode); this adds
    what the protocol requires of the values: every value within its bounds
    (cosim.contracts.scene_bounds: a scene outside them is rejected whole), at most
    `max_bumps` bumps, only patterns the device renders. Magnitudes above the force limit
    (within the bounds) are acceptable: the device clamps the sum to `force_limit_N`.
    """
    problems = bound_problems(scene)
    names = set(info.patterns)
    if scene.friction is not None and "friction" not in names:
        problems.append("friction not supported")
    if scene.bumps and "bump" not in names:
        problems.append("bump not supported")
    if len(scene.bumps) > info.max_bumps:
        problems.append(f"{len(scene.bumps)} bumps, at most {info.max_bumps}")
    if scene.graininess is not None and "graininess" not in names:
        problems.append("graininess not supported")
    if scene.return_force is not None and "return_force" not in names:
        problems.append("return_force not supported")
    return "; ".join(problems)


def limit_scene(scene: HapticScene, force_limit_N: float) -> HapticScene:
    """`scene` with every pattern's force magnitude clamped to `force_limit_N`.

    The adapter's share of the force limit: one pattern never asks for more than the limit.
    The device itself clamps the sum of the patterns (force_ref_N) to the limit.
    """

    def cap(x: float) -> float:
        return min(x, force_limit_N)

    rep = msgspec.structs.replace
    changes: dict[str, Any] = {}
    f = scene.friction
    if f is not None and max(f.coulomb_N, f.stiction_N) > force_limit_N:
        changes["friction"] = rep(f, coulomb_N=cap(f.coulomb_N), stiction_N=cap(f.stiction_N))
    if any(b.max_N > force_limit_N for b in scene.bumps):
        changes["bumps"] = tuple(rep(b, max_N=cap(b.max_N)) for b in scene.bumps)
    g = scene.graininess
    if g is not None and 2.0 * g.max_N > force_limit_N:  # the grain peaks at 2 max_N (Eq. 9)
        changes["graininess"] = rep(g, max_N=0.5 * force_limit_N)
    r = scene.return_force
    if r is not None and r.force_N > force_limit_N:
        changes["return_force"] = rep(r, force_N=force_limit_N)
    return rep(scene, **changes) if changes else scene


class ProtocolDevice:
    """`device` on `bus` as a lever-protocol device; `run(stop)` or call `step()` yourself."""

    def __init__(
        self,
        bus: Bus,
        device: LeverDevice,
        info: DeviceInfo,
        *,
        state_rate_Hz: float | None = None,
        intent0_m: float | None = None,
        clock: Callable[[], float] = time.monotonic,
        remote_scenes_only: bool = False,
    ) -> None:
        """`remote_scenes_only`: the scenes of this process's own session come by `take_scene`
        (its cue logic runs here: `cosim lever`), so the subscriber takes only other sessions'
        (a scene through Zenoh's local delivery woke a callback thread for each one)."""
        rate = float(state_rate_Hz if state_rate_Hz is not None else info.state_rate_Hz)
        require(100.0 <= rate <= 1000.0, "state_rate_Hz", rate, "in [100, 1000] Hz")
        require(
            abs(TICK_HZ / round(TICK_HZ / rate) - rate) < 1e-6,
            "state_rate_Hz",
            rate,
            f"{TICK_HZ} Hz / a whole number of ticks (100, 125, 200, 250, 400, 500, 1000 Hz ...)",
        )
        require(
            0 < info.scene_timeout_s <= 0.1,
            "scene_timeout_s",
            info.scene_timeout_s,
            "in (0, 0.1] s",
        )
        self.bus = bus
        self.device = device
        self.info = msgspec.structs.replace(info, state_rate_Hz=rate)
        self.ticks_per_step = round(TICK_HZ / rate)
        self.tick = 0
        self._clock = clock
        self._lock = threading.Lock()
        self._new_scene: HapticScene | None = None
        self._scene_rx_s: float | None = None
        self._scene_active = False
        self._timed_out = False
        """The watchdog has tripped: states carry `scene_timeout` until a valid scene comes."""
        self._intent_m = intent0_m
        self.scenes_accepted = 0
        self.scenes_rejected = 0
        self.watchdog_trips = 0
        self.last_state: LeverState | None = None
        k = bus.keys
        self._state_pub = bus.publisher(k.state, LeverState)
        self._scene_sub = bus.on_message(
            k.scene, HapticScene, self._on_scene, remote_only=remote_scenes_only
        )
        self._intent_sub = bus.latest(k.intent, LeverIntent)
        self._queryable = bus.queryable(k.info, lambda: self.info)
        self._token: Any = None
        """alive/device, declared after the first state is out: "alive" means "ready"."""

    # -------------------------------------------------------------------------- inputs

    def _on_scene(self, scene: HapticScene, key: str) -> None:
        why = scene_problems(scene, self.info)
        if why:
            self.scenes_rejected += 1
            self.bus.stats.rejected(key, f"scene out of range: {why}")
            return
        scene = limit_scene(scene, self.info.force_limit_N)
        with self._lock:
            self._new_scene = scene
            self._scene_rx_s = self._clock()
            self.scenes_accepted += 1

    def take_scene(self, scene: HapticScene) -> None:
        """A scene this process published on lever/scene (as sent: its seq and time), handed
        over directly (`remote_scenes_only`): checked and taken as one from the bus is."""
        self._on_scene(scene, self.bus.keys.scene)

    # ---------------------------------------------------------------------------- step

    def step(self) -> LeverState:
        """One state period: apply the newest scene (or the watchdog), advance, publish."""
        now = self._clock()
        with self._lock:
            scene, self._new_scene = self._new_scene, None
            rx_s = self._scene_rx_s
        if scene is not None:
            try:
                self.device.set_scene(scene)
                self._scene_active = True
                self._timed_out = False
            except ParameterError as exc:  # the device's own check (scene_problems mirrors it)
                self.scenes_rejected += 1
                self.scenes_accepted -= 1
                self.bus.stats.rejected(self.bus.keys.scene, f"scene refused by the device: {exc}")
        elif self._scene_active and (rx_s is None or now - rx_s > self.info.scene_timeout_s):
            self.device.set_scene(None)  # the watchdog: fade to neutral
            self._scene_active = False
            self._timed_out = True
            self.watchdog_trips += 1
        intent = self._intent_sub.latest()
        if intent is not None:
            self._intent_m = intent.position_m
        if self._intent_m is None:
            self._intent_m = self.last_state.position_m if self.last_state is not None else 0.0
        self.device.advance(self.ticks_per_step, self._intent_m)
        self.tick += self.ticks_per_step
        state = self.device.state(t_s=self.tick / TICK_HZ, seq=0, step=-1)
        if self._timed_out and not state.faults & SCENE_TIMEOUT:
            state = msgspec.structs.replace(state, faults=state.faults | SCENE_TIMEOUT)
        self.last_state = self._state_pub.put(state)
        if self._token is None:
            self._token = self.bus.token("device")
        return self.last_state

    def hold(self) -> LeverState:
        """Publish the device's state again without advancing it: its clock is held (the
        host's run is paused), so the state keeps its time and the host still sees it fresh."""
        state = self.device.state(t_s=self.tick / TICK_HZ, seq=0, step=-1)
        self.last_state = self._state_pub.put(state)
        if self._token is None:
            self._token = self.bus.token("device")
        return self.last_state

    def run(
        self,
        stop: threading.Event | None = None,
        duration_s: float | None = None,
        rt_priority: bool = False,
    ) -> dict[str, Any]:
        """Step in real time until `stop` is set or `duration_s` has passed; return stats().

        rt_priority: the loop's thread, and Zenoh's threads that carry its states, in the
        real-time scheduling class while it runs (cosim.bus.pacing.PriorityLease), as `cosim
        lever` does: a device in a process of its own on a shared machine is otherwise starved
        by any busy neighbour at the same priority (states late or dropped). Off for a device
        run inside another program's process (its other threads would be raised too)."""
        stop = stop or threading.Event()
        pacer = Pacer(self.ticks_per_step / TICK_HZ, spin_s=0.0)
        lease = PriorityLease() if rt_priority else None
        t_end = None if duration_s is None else time.monotonic() + duration_s
        try:
            while not stop.is_set() and (t_end is None or time.monotonic() < t_end):
                pacer.wait()
                if lease is not None:
                    lease.renew()  # the first time raises; then Zenoh's new threads too
                self.step()
        finally:
            if lease is not None:
                lease.close()
        out = self.stats()
        out["pacing"] = pacer.stats()
        return out

    def stats(self) -> dict[str, Any]:
        return {
            "ticks": self.tick,
            "scenes_accepted": self.scenes_accepted,
            "scenes_rejected": self.scenes_rejected,
            "watchdog_trips": self.watchdog_trips,
            "bus": self.bus.stats.snapshot(),
        }

    def close(self) -> None:
        """Undeclare everything (the session itself belongs to the caller)."""
        for ent in (self._state_pub, self._scene_sub, self._intent_sub):
            ent.undeclare()
        for ent in (self._queryable, self._token):
            if ent is not None:
                with contextlib.suppress(Exception):  # already gone with its session
                    ent.undeclare()


def sim_info(device: SimLever, state_rate_Hz: float = DEFAULT_STATE_RATE_HZ) -> DeviceInfo:
    """The DeviceInfo of a SimLever at a state rate (`SimLever.info`: from its parameters)."""
    return device.info(state_rate_Hz=state_rate_Hz)


def main(argv: list[str] | None = None) -> int:
    """`python -m lever.protocol_device`: the simulated lever alone, speaking the protocol."""
    ap = argparse.ArgumentParser(prog="python -m lever.protocol_device", description=main.__doc__)
    busmod.add_bus_arguments(ap, listen_default=None, connect_default=[busmod.DEFAULT_ENDPOINT])
    ap.add_argument("--rate", type=float, default=DEFAULT_STATE_RATE_HZ, help="state rate in Hz")
    ap.add_argument("--hand", default="a", help="simulated hand model (lever.device.HANDS)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    ap.add_argument(
        "--no-rt",
        action="store_true",
        help="do not ask for the real-time scheduling class (SCHED_RR) for the state loop",
    )
    args = ap.parse_args(argv)
    try:
        if args.hand not in HANDS:
            raise UserError(f"unknown hand {args.hand!r}: one of {', '.join(sorted(HANDS))}")
        SimLever().advance(10, 0.0)  # compile (or load) the kernel before going on the bus
        sim = SimLever(hand=HANDS[args.hand], seed=args.seed)
        stop = threading.Event()
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        with busmod.open_bus(busmod.config_from_namespace(args)) as bus:
            dev = ProtocolDevice(bus, sim, sim_info(sim, state_rate_Hz=args.rate))
            try:
                dev.run(stop, duration_s=args.duration, rt_priority=not args.no_rt)
            except KeyboardInterrupt:
                pass
            finally:
                dev.close()
    except UserError as exc:
        print(f"lever.protocol_device: error: {exc}", file=sys.stderr)
        return exc.exit_code
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
