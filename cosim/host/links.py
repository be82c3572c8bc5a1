"""The host's side of the lever over the bus: `LockstepLink` and `RealtimeLink`.

Both implement the host's `LeverLink` interface (as `InProcessLink` in cosim/host/mission.py does):
`exchange(step, t_s, pt, intent, cues_on) -> LeverState | None` and `close()`. `None` means
the lever is lost (its liveliness token is gone, or no valid answer came): the host then uses
`cosim.host.failsafe.Failsafe`. A lever controller that comes back (a restarted `cosim lever`) is
taken back at the next exchange, without restarting the host.

- Lockstep: every exchange publishes a `LeverStep` request on host/step and waits for the
  `LeverReply` of that step on lever/reply (re-sending the request every `resend_s`, since a
  message can be lost while subscriptions propagate). The reply carries exactly the scene and
  the state the in-process `LeverController` would return, so a recording is the same.
- Real time: every exchange publishes the request as a latest value and returns the newest
  `LeverState` the lever published on lever/state (if fresh): no waiting. `lag` statistics are
  the wall-clock round trip host -> cue logic -> host: from sending a request to the exchange
  that reads the scene the lever controller computed from it (labelled with the request's
  time; the states and scenes wait in Zenoh's FIFOs for the exchanging thread).

Both also publish the step's powertrain state on host/powertrain and the pilot's intent on
lever/intent, each only while someone subscribes: a device's stand-in hand reads the intent
(`lever.protocol_device`), observers of one's own the powertrain (the web view reads the
host's frames instead, host/observer: cosim.host.observer_frames); and they count link-level
events (`events`).
`cosim.bus.pacing.Pacer` paces the real-time loops.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from cosim.bus import READ_MAX, Bus, BusConfig, LatestValue, open_bus
from cosim.bus.pacing import PriorityLease
from cosim.contracts.errors import UserError
from cosim.contracts.messages import (
    Event,
    HapticScene,
    LeverIntent,
    LeverPresence,
    LeverReply,
    LeverState,
    LeverStep,
    PowertrainState,
)
from cosim.host.device_watch import DeviceWatch
from cosim.host.seq_streams import SeqStreams
from lever.cues import CUE_RULES

LOCKSTEP_LOST_S = 15.0
"""A lockstep run whose lever has not answered for this long (wall clock) stops with exit 3:
lockstep has no pace of its own without it (issue 15: it flew on unpaced and said `completed`).
Long enough for a lever restarted by hand (a cold start compiles the kernel in seconds)."""


class LeverLostError(UserError):
    """Lockstep without its lever: exit code 3."""

    exit_code = 3


class _BusLink:
    """What both links share: the bus, the publishers, the lever's liveliness, events."""

    def __init__(
        self,
        bus: Bus | BusConfig,
        *,
        reliable: bool,
        publish_powertrain: bool = True,
        token: bool = True,
    ) -> None:
        self._owns_bus = isinstance(bus, BusConfig)
        self.bus: Bus = open_bus(bus) if isinstance(bus, BusConfig) else bus
        k = self.bus.keys
        self._lock = threading.Lock()
        self.events: list[Event] = []
        """Link events (kind "lever_link_down" / "lever_link_up", detail: how it was seen)."""
        self.lost_count = 0
        self.up = False
        self.last_scene: HapticScene | None = None
        self.last_state: LeverState | None = None
        self._last_t_s = 0.0
        self._lease: PriorityLease | None = None
        """Real time: the SCHED_RR lease of the exchanging thread (RealtimeLink)."""
        self._req = self.bus.publisher(k.step, LeverStep, reliable=reliable)
        # the powertrain state and the intent are put just before the request, not express: on
        # each link they go in one batch with what follows (to the view: the two in one write
        # instead of two; to the lever: the intent with the request), not one write each
        self._pt = (
            self.bus.publisher(k.powertrain, PowertrainState, observers_only=True, express=False)
            if publish_powertrain
            else None
        )
        # to other processes only: the host's own subscription to lever/intent (the web view's
        # virtual lever) must not receive the pilot's intent back every step
        self._intent = self.bus.publisher(
            k.intent, LeverIntent, observers_only=True, remote_only=True, express=False
        )
        self.watch = self.bus.watch("lever", on_change=self._on_alive)
        self._presence: Any = None
        if token:
            # the host's answer to a starting `cosim lever` (its look for a second controller):
            # declared before the host's token, which the look waits for first
            self._presence = self.bus.queryable(
                k.lever_held, lambda: LeverPresence(held=self.watch.alive())
            )
            self.bus.token("host")

    def _on_alive(self, key: str, alive: bool) -> None:
        if not alive:
            with self._lock:
                self._down("liveliness token gone")

    def _down(self, detail: str) -> None:
        """Record a lost lever (caller holds the lock or is the exchange thread)."""
        if self.up:
            self.up = False
            self.lost_count += 1
            self.events.append(Event(t_s=self._last_t_s, kind="lever_link_down", detail=detail))

    def _mark_up(self, t_s: float) -> None:
        if self.up:  # the common case (every answered exchange): no lock
            return
        with self._lock:
            if not self.up:
                self.up = True
                self.events.append(Event(t_s=t_s, kind="lever_link_up", detail="lever answering"))

    def pop_events(self) -> list[Event]:
        with self._lock:
            out, self.events = self.events, []
        return out

    def _check_cues(self, scene: HapticScene | None, key: str) -> None:
        """A cue name this host does not know (a newer lever controller's rule) is counted;
        the scene is kept (cosim.host.summary counts only the names it knows)."""
        if scene is not None and scene.cues and any(c not in CUE_RULES for c in scene.cues):
            self.bus.stats.refused(key, "unknown cue name")

    @property
    def healthy(self) -> bool:
        return self.up and self.watch.alive()

    @property
    def newest_state(self) -> LeverState | None:
        """The newest lever state read, flown or not (lockstep: the last reply's)."""
        return self.last_state

    def wait_for_lever(self, timeout_s: float = 10.0) -> bool:
        """Block until a lever controller's liveliness token is seen."""
        return self.watch.wait_alive(timeout_s)

    def _publish_inputs(self, step: int, t_s: float, pt: PowertrainState | None, intent, cues_on):
        self._last_t_s = t_s
        req = (
            LeverStep(step=step, powertrain=pt, intent=intent, cues_on=cues_on)
            if pt is not None
            else None
        )
        if pt is not None and self._pt is not None:
            self._pt.put(pt)
        if intent is not None:
            self._intent.put(intent)
        return req

    def stats(self) -> dict[str, Any]:
        return {"lever_lost_count": self.lost_count, "lever_up": self.healthy}

    def pump(self) -> None:
        """Read what waits for the link (nothing to read but in lockstep)."""

    def _inputs(self) -> tuple[Any, ...]:
        return ()

    def close(self) -> None:
        if self._lease is not None:
            self._lease.close()
        # the presence answer goes with the watch it answers from (a bus this link does not
        # own lives on: a frozen watch would refuse the run's next controller)
        for ent in (self._req, self._pt, self._intent, self._presence, self.watch, *self._inputs()):
            if ent is not None:
                ent.undeclare()
        if self._owns_bus:
            self.bus.close()


class LockstepLink(_BusLink):
    """Host side of lockstep: one request a step, wait for that step's reply.

    The wait spins: the host's thread polls the reply channel (`PollReader.poll`) without
    sleeping for up to `spin_s`, then every 0.2 ms. A thread that sleeps lets its CPU go idle,
    and waking it again costs this kind of virtual machine 100-150 us a hop; measured here
    (2 processes on loopback, a 600-byte message each way, 4,000 round trips): mean 380 us
    with a blocking queue, 100 us with the spinning poll. The host has nothing else to do
    while it waits, and the lever's compute is ~30 us, so the spin costs little CPU.

    `exchange_p50_us` / `exchange_p99_us` (`stats`): the round trip of an answered exchange,
    timed from just before the request is put on the bus to the reply's arrival, so it can never
    be shorter than the transport's own round trip (`cosim bench`: `bus_rtt_*`).

    `reply_timeout_s`: with the lever's token present but no reply for this long, the lever is
    taken as lost for this step (a hung process is usually dropped sooner, by the link lease);
    before a lever's first answer the limit is `first_reply_timeout_s` (a lever that just
    started may still be compiling its kernel). While the token is absent, `exchange` returns
    None at once (the host runs on, fail-safe).
    """

    def __init__(
        self,
        bus: Bus | BusConfig,
        *,
        reply_timeout_s: float = 2.0,
        first_reply_timeout_s: float = 30.0,
        resend_s: float = 0.05,
        spin_s: float = 0.01,
        publish_powertrain: bool = True,
    ) -> None:
        super().__init__(bus, reliable=True, publish_powertrain=publish_powertrain)
        self.reply_timeout_s = reply_timeout_s
        self.first_reply_timeout_s = first_reply_timeout_s
        self._answered = False
        self.resend_s = resend_s
        self.spin_s = spin_s
        self.resent = 0
        self.timeouts = 0
        self.lost_limit_s = LOCKSTEP_LOST_S
        self._silent_since: float | None = None
        """perf_counter() since the lever last answered (None: it answers)."""
        self._mute_token = False
        """The token is there but its holder did not answer: do not wait for it again each
        step (issue 15: a forged alive/lever token made lockstep crawl, 2.5 s a step)."""
        self._replies = self.bus.poller(self.bus.keys.reply, LeverReply, 4096)
        self._rtt_s: list[float] = []

    def pump(self) -> None:
        """Read (and count) whatever waits on lever/reply: a host that is not exchanging
        (paused) calls this now and then, so that nothing piles up unread."""
        while self._replies.poll() is not None:
            pass

    def exchange(
        self,
        step: int,
        t_s: float,
        pt: PowertrainState | None,
        intent: LeverIntent | None,
        cues_on: bool = True,
    ) -> LeverState | None:
        if pt is None:
            raise ValueError("LockstepLink.exchange needs the powertrain state")
        req = self._publish_inputs(step, t_s, pt, intent, cues_on)
        clock = time.perf_counter
        t0 = clock()  # the round trip starts before the request is sent (its put included)
        self._req.put(req, t_s=t_s)
        if not self.watch.alive():
            with self._lock:
                self._down("liveliness token absent")
            return self._lost(t0)
        state = self._wait_reply(req, step, t_s, t0)
        if state is None:
            return self._lost(t0)
        self._silent_since, self._mute_token = None, False
        return state

    def _lost(self, now: float) -> LeverState | None:
        """No answer this step; past `lost_limit_s` without one, the run cannot go on."""
        if self._silent_since is None:
            self._silent_since = now
        elif now - self._silent_since > self.lost_limit_s:
            held = (
                " (its liveliness token is held, but nobody answers)" if self.watch.alive() else ""
            )
            raise LeverLostError(
                f"lockstep: the lever controller has not answered for {self.lost_limit_s:g} s"
                f"{held}: a lockstep run has no pace without it"
            )
        return None  # lost this step: the host's fail-safe flies on

    def _wait_reply(self, req: LeverStep, step: int, t_s: float, t0: float) -> LeverState | None:
        clock = time.perf_counter
        poll = self._replies.poll
        next_check = t0 + 0.001
        next_resend = t0 + self.resend_s
        spin_end = t0 + self.spin_s
        timeout_s = self.reply_timeout_s if self._answered else self.first_reply_timeout_s
        if self._mute_token:
            timeout_s = self.resend_s  # a token nobody answers behind: a glance, not a wait
        deadline = t0 + timeout_s
        while True:
            reply = poll()
            if reply is not None:
                if reply.step != step:
                    continue  # an answer to an earlier (re-sent) request
                now = clock()
                self._answered = True
                self._rtt_s.append(now - t0)
                if len(self._rtt_s) > 200_000:
                    del self._rtt_s[:100_000]
                self._mark_up(t_s)
                self._check_cues(reply.scene, self.bus.keys.reply)
                self.last_scene, self.last_state = reply.scene, reply.state
                return reply.state
            now = clock()
            if now < next_check:
                continue
            next_check = now + 0.001
            if not self.watch.alive():
                with self._lock:
                    self._down("liveliness token gone while waiting")
                return None
            if now >= deadline:
                self.timeouts += 1
                with self._lock:
                    if not self._mute_token:
                        self.events.append(
                            Event(
                                t_s=t_s,
                                kind="lever_token_silent",
                                detail=f"{self.bus.keys.alive('lever')} is held but no reply "
                                f"came within {timeout_s} s (a hung or forged peer): not "
                                "waited for again until it answers",
                            )
                        )
                    self._mute_token = True
                    self._down(f"no reply within {timeout_s} s")
                return None
            if now >= next_resend:
                self.resent += 1
                self._req.put(req, t_s=t_s)
                next_resend = now + self.resend_s
            if now >= spin_end:
                time.sleep(0.0002)  # a slow or stalled lever: stop burning the core
                next_check = 0.0

    def _inputs(self) -> tuple[Any, ...]:
        return (self._replies,)

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        rtt = np.asarray(self._rtt_s) * 1e6
        out.update(mode="lockstep", resent=self.resent, timeouts=self.timeouts)
        if rtt.size:
            out["exchange_p50_us"] = round(float(np.percentile(rtt, 50)), 1)
            out["exchange_p99_us"] = round(float(np.percentile(rtt, 99)), 1)
        return out


class RealtimeLink(_BusLink):
    """Host side of real time: publish the latest inputs, return the newest fresh lever state.

    A state older than `stale_s` (wall clock) or a missing token gives None (the host's
    fail-safe takes over). `lag`: wall time from a request to the exchange that reads the scene
    computed from it (the lever's states and scenes are read at each exchange, on its thread).
    `watch_device`: the state also passes the device checks of cosim.host.device_watch (the
    device's token, its info, one state source, the position within the stroke).
    """

    def __init__(
        self,
        bus: Bus | BusConfig,
        *,
        stale_s: float = 0.1,
        publish_powertrain: bool = True,
        priority: bool = True,
        watch_device: bool = True,
    ) -> None:
        super().__init__(bus, reliable=False, publish_powertrain=publish_powertrain)
        self.device = DeviceWatch(self.bus) if watch_device else None
        self._lease = PriorityLease() if priority else None
        """The exchanging thread runs in SCHED_RR while it exchanges (see raise_priority: a
        Pacer demotes it if the loop saturates, e.g. at a high speed factor; the lease when
        the exchanges stop)."""
        self.stale_s = stale_s
        self.stale_count = 0
        self.state_gate = SeqStreams()
        """One state source at a time (issue 15): a second one's states are refused, counted
        and never flown, until the first one has been silent for its idle time."""
        self._state: LatestValue[LeverState] = LatestValue()
        # the lever's states and scenes wait in Zenoh's FIFOs and are read on the exchanging
        # thread, every exchange (`_read_inputs`; docs/bus.md, the readers): a callback thread
        # of zenoh-python's stays in the ordinary class while the exchanging thread is in
        # SCHED_RR, and under load it fell behind by seconds, so the host flew states that old
        self._states = self.bus.poller(self.bus.keys.state, LeverState, 8192)
        self._sent_wall: dict[float, float] = {}
        """Request time t_s -> perf_counter() when it was sent (the newest 1000). The host's
        loop adds to it and the reads take from it (the idle reader's thread too): under
        `_sent_lock`."""
        self._sent_lock = threading.Lock()
        self._lag_s: list[float] = []
        self._scene: LatestValue[HapticScene] = LatestValue()
        self._scenes = self.bus.poller(self.bus.keys.scene, HapticScene, 8192)
        self._read_lock = threading.Lock()
        self._read_at = time.monotonic()
        self._idle_stop = threading.Event()
        self._idle = threading.Thread(target=self._read_while_idle, name="link-idle", daemon=True)
        self._idle.start()

    IDLE_READ_S = 0.02
    """While no exchange reads (the run not started yet, a prompt of `on_start`, a pause, a
    stalled loop), a thread of the link's reads this often: the FIFOs never fill (a full one
    would stop Zenoh's reading from the lever) and a state's arrival is known to this much."""

    def _on_state(self, state: LeverState, key: str) -> None:
        if self.device is not None:
            self.device.states.see(state.seq)  # every source counted (its second-source event)
        why = self.state_gate.admit(state.seq)
        if why:  # a second source: counted, never flown
            self.bus.stats.refused(key, why)
            return
        self._state.put(state)
        if self.device is not None:
            self.device.on_state(state, key)

    def _on_scene(self, scene: HapticScene, key: str) -> None:
        """A scene is labelled with the time of the request it answered: the round trip."""
        self._check_cues(scene, key)
        self._scene.put(scene)
        if self.device is not None:
            self.device.on_scene(scene, key)
        with self._sent_lock:
            sent = self._sent_wall.pop(scene.t_s, None)
        if sent is not None:
            self._lag_s.append(time.perf_counter() - sent)
            if len(self._lag_s) > 200_000:
                del self._lag_s[:100_000]

    def _read_inputs(self, block: bool = True) -> None:
        """What the lever sent since the last read (up to READ_MAX of each), in order: each
        state through the gate and the device checks, each scene. `block=False` (the
        exchanging thread) skips the read while the idle reader is at it: the real-time thread
        never waits for an ordinary one."""
        if not self._read_lock.acquire(blocking=block):
            return
        try:
            key_state, key_scene = self.bus.keys.state, self.bus.keys.scene
            self._states.drain(lambda st: self._on_state(st, key_state), READ_MAX)
            self._scenes.drain(lambda sc: self._on_scene(sc, key_scene), READ_MAX)
            self._read_at = time.monotonic()
        finally:
            self._read_lock.release()

    def _read_while_idle(self) -> None:
        while not self._idle_stop.wait(self.IDLE_READ_S):
            if time.monotonic() - self._read_at >= self.IDLE_READ_S:
                self._read_inputs()

    def pump(self) -> None:
        """Read (and count) what waits for the link: a host that is not exchanging (paused)
        calls this now and then, so that the FIFOs never fill (a full one stops Zenoh's
        reading from the lever)."""
        self._read_inputs()
        scene = self._scene.latest()
        if scene is not None:
            self.last_scene = scene

    def exchange(
        self,
        step: int,
        t_s: float,
        pt: PowertrainState | None,
        intent: LeverIntent | None,
        cues_on: bool = True,
    ) -> LeverState | None:
        if self._lease is not None:
            self._lease.renew()
        self._read_inputs(block=False)
        req = self._publish_inputs(step, t_s, pt, intent, cues_on)
        if req is not None:
            with self._sent_lock:  # (unlocked, a CI run's host died: "dictionary changed size
                # during iteration", the scene thread's pop inside the oldest-key lookup)
                self._sent_wall[t_s] = time.perf_counter()
                if len(self._sent_wall) > 1000:
                    del self._sent_wall[next(iter(self._sent_wall))]
            self._req.put(req, t_s=t_s)
        scene = self._scene.latest()
        if scene is not None:
            self.last_scene = scene
        self._state.latest()
        if not self.watch.alive():
            with self._lock:
                self._down("liveliness token absent")
            return None
        state = self._state.last
        age = self._state.age_s()
        if state is None or age is None or age > self.stale_s:
            if state is not None:
                self.stale_count += 1
                with self._lock:
                    self._down(f"lever state older than {self.stale_s} s")
            return None
        why = self.device.check(t_s, state) if self.device is not None else ""
        if why:
            with self._lock:
                self._down(why)
            return None
        self._mark_up(t_s)
        self.last_state = state
        return state

    @property
    def newest_state(self) -> LeverState | None:
        """The newest state that passed the one-source gate, flown or not: one the exchange
        judged stale, out of its stroke or before the device's DeviceInfo is shown as it came."""
        return self._state.last

    def not_ready(self) -> str:
        """Why an exchange now would not fly the lever's state ("" when it would): the
        lever's and the device's tokens, a fresh state, the device's DeviceInfo. Read only: no
        event (the exchange judges the state itself, position included); what the lever sent
        is read and counted, as an exchange does."""
        self._read_inputs()
        if not self.watch.alive():
            return "the lever controller's liveliness token is absent"
        if self.device is not None and not self.device.alive():
            return f"the device's liveliness token {self.bus.keys.alive('device')} is absent"
        self._state.latest()
        age = self._state.age_s()
        if self._state.last is None or age is None or age > self.stale_s:
            return f"no lever state on {self.bus.keys.state} in the last {self.stale_s:g} s"
        if self.device is not None and self.device.info is None:
            return f"no DeviceInfo answer on {self.bus.keys.info} yet"
        return ""

    def wait_ready(self, timeout_s: float) -> str:
        """Wait (wall clock) until an exchange would fly the lever's state: a real-time run
        starts its clock only then, so that its first steps are not flown on the fail-safe
        (measured before: every real-time run of the short mission at x10 began with
        `lever_lost` at 0.0 s, the lever taken back at 0.7-0.9 s and its demand rate-limited
        until 7.5 s, into the take-off roll). "" when ready, else why not at the deadline."""
        deadline = time.monotonic() + timeout_s
        while why := self.not_ready():
            if time.monotonic() >= deadline:
                return why
            time.sleep(0.005)  # polling interval: the lever's states come at 200 Hz or more
        return ""

    @property
    def healthy(self) -> bool:
        return super().healthy and (self.device is None or self.device.alive())

    def pop_events(self) -> list[Event]:
        out = super().pop_events()
        return out + self.device.pop_events() if self.device is not None else out

    def close(self) -> None:
        self._idle_stop.set()
        self._idle.join(timeout=1.0)
        self._read_inputs()  # what came since the last read, through the gate and the checks
        if self.device is not None:
            self.device.close()
        super().close()

    def _inputs(self) -> tuple[Any, ...]:
        return (self._states, self._scenes)

    def lag_stats(self) -> dict[str, float]:
        lag = np.asarray(self._lag_s) * 1e3
        if lag.size == 0:
            return {}
        return {
            "lag_p50_ms": round(float(np.percentile(lag, 50)), 3),
            "lag_p99_ms": round(float(np.percentile(lag, 99)), 3),
            "lag_max_ms": round(float(lag.max()), 3),
        }

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        out.update(mode="realtime", stale=self.stale_count, **self.lag_stats())
        if self.device is not None:
            out.update(self.device.stats())
        return out
