"""Loops paced on the wall clock (`Pacer`) and real-time scheduling priority.

Used by the real-time host, `cosim lever` and the lever protocol's reference device.
"""

from __future__ import annotations

import contextlib
import os
import re
import threading
import time
from collections.abc import Iterator

import numpy as np

RR_PRIORITY = 10
"""The SCHED_RR priority of a real-time loop's thread (`cosim lever`'s, the host's exchange,
the reference device's, `cosim check-lever`'s)."""
RR_OTHERS_PRIORITY = 5
"""The SCHED_RR priority of the other threads of such a process (Zenoh's), below its loop."""

_RR_THREADS: set[int] = set()
"""Threads raise_priority put in SCHED_RR (a Pacer demotes its thread if the loop saturates)."""
_SAVED: dict[int, tuple[int, int]] = {}
"""Thread -> (scheduling policy, niceness) before raise_priority, for restore_priority."""
_DEMOTED: set[int] = set()
"""Threads a Pacer demoted (a later Pacer of the same thread, a new flight's, may promote)."""
_CLASS_LOCK = threading.Lock()
"""Held while a thread is promoted and while its owner puts it back (the lease's watchdog is
another thread): a thread put back is never promoted after."""


def _ordinary_policy(saved: tuple[int, int] | None) -> int:
    """The class a thread goes back to when it leaves SCHED_RR: the non-real-time one it was
    started in (SCHED_BATCH, or SCHED_IDLE: `chrt -i 0` asked for idle CPU only), else
    SCHED_OTHER. Its niceness is the caller's (-5 for a demoted loop, whatever it started at)."""
    batch_idle = (getattr(os, "SCHED_BATCH", -1), getattr(os, "SCHED_IDLE", -1))
    if saved is not None and saved[0] in batch_idle:
        return saved[0]
    return os.SCHED_OTHER


def _set_ordinary(niceness: int, policy: int = os.SCHED_OTHER, tid: int = 0) -> None:
    try:
        os.sched_setscheduler(tid, policy, os.sched_param(0))
        os.setpriority(os.PRIO_PROCESS, tid, niceness)
    except (OSError, AttributeError):
        pass


def _demote(niceness: int = -5) -> None:
    _set_ordinary(niceness, _ordinary_policy(_SAVED.get(threading.get_ident())))
    _RR_THREADS.discard(threading.get_ident())


def _promote() -> bool:
    """The calling thread back in SCHED_RR (a demoted loop whose load fell)."""
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(RR_PRIORITY))
    except (OSError, AttributeError):
        return False
    _RR_THREADS.add(threading.get_ident())
    return True


def refresh_other_threads(niceness: int = -5, rr: bool = True) -> None:
    """Re-apply raise_priority's treatment of the other threads (Zenoh starts a thread or two
    for each new peer link; call this now and then from a real-time loop)."""
    _nice_other_threads(niceness, rr)


ZENOH_THREAD_NAMES = re.compile(r"(app|application|acc|accept|tx|rx|net)(-\d+)?", re.I)
"""The names Zenoh's runtime gives its threads (zenoh-runtime's ZRuntime: app-0, net-0, acc-0,
tx-0, rx-0; Application, Net, ... in older releases), as /proc shows them
(tests/cosim/test_bus.py checks that an open session has such threads)."""


def zenoh_threads() -> list[int]:
    """The ids of the process's Zenoh runtime threads, by their names, the calling thread
    never: the program's own Python threads (a test's, a view's, numpy's, which all carry the
    process's name) are never moved by a real-time loop."""
    me, out = threading.get_native_id(), []
    for tid in _thread_ids():
        if tid == me:
            continue
        try:
            with open(f"/proc/self/task/{tid}/comm") as f:
                name = f.read().strip()
        except OSError:  # a thread that ended meanwhile
            continue
        if ZENOH_THREAD_NAMES.fullmatch(name):
            out.append(tid)
    return out


def _nice_other_threads(niceness: int, rr: bool = False) -> None:
    """Give the process's Zenoh threads (its I/O and dispatch threads, which deliver the
    messages a real-time loop waits for) a higher CFS weight too (Linux: nice is per thread);
    rr=True puts them in SCHED_RR below the loop (RR_OTHERS_PRIORITY): a Zenoh thread
    preempted while it holds the GIL would otherwise stall the real-time loop behind it. The
    program's other Python threads keep their class: in SCHED_RR, every process they start
    would inherit it (a test's pytest process moved so started its later runs in SCHED_RR)."""
    for tid in zenoh_threads():
        with contextlib.suppress(OSError, AttributeError):
            if rr:
                os.sched_setscheduler(tid, os.SCHED_RR, os.sched_param(RR_OTHERS_PRIORITY))
            else:
                os.setpriority(os.PRIO_PROCESS, tid, niceness)


def raise_priority(niceness: int = -5, realtime: bool = False, others_rr: bool = False) -> str:
    """Ask the OS to schedule this thread ahead of ordinary ones; returns what was granted
    ("rr", "nice" or ""). `restore_priority()` undoes it (the links do so on close).

    realtime=True asks for the round-robin real-time class (SCHED_RR, RR_PRIORITY) for the
    calling thread, for a paced loop whose work a period is small (the lever node: a cue step
    and a device step, ~50 us, plus a spin of at most a tenth of the period): such a thread
    runs before every ordinary one, and Linux's real-time throttling still leaves 5 % of each
    core to the rest. Measured here on a loaded 2-core machine: pacing lateness p99 0.9 ms
    with SCHED_RR against 18 ms at nice -5. A `Pacer` whose loop keeps more than half its
    periods busy (its CPU time; a host at a high speed factor) puts its thread back in the
    ordinary class, so a saturated loop cannot hold a core, and back in SCHED_RR once its load
    falls under a quarter. Otherwise (or if SCHED_RR is refused) a higher
    CFS weight (nice). `others_rr`: the process's other threads (Zenoh's) in SCHED_RR too,
    below the loop: their work is bounded by the message rate, and one preempted while it
    holds the GIL would otherwise stall the real-time loop behind it.
    """
    tid = threading.get_ident()
    try:
        _SAVED.setdefault(tid, (os.sched_getscheduler(0), os.nice(0)))
    except (OSError, AttributeError):
        return ""
    if realtime:
        _nice_other_threads(niceness, rr=others_rr)
        try:
            os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(RR_PRIORITY))
            _RR_THREADS.add(tid)
            return "rr"
        except (OSError, AttributeError):
            pass
    try:
        os.nice(niceness - os.nice(0))
        return "nice"
    except (OSError, AttributeError):
        return ""


def restore_priority() -> None:
    """Put the calling thread back where it was before raise_priority."""
    with _CLASS_LOCK:
        saved = _SAVED.pop(threading.get_ident(), None)
        _RR_THREADS.discard(threading.get_ident())
        _DEMOTED.discard(threading.get_ident())
        if saved is not None:
            _set_ordinary(saved[1], _ordinary_policy(saved))


def _thread_ids() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except (OSError, ValueError):
        return []


def _thread_class(tid: int) -> tuple[int, int, int] | None:
    """(policy, real-time priority, niceness) of thread `tid`, None if unreadable."""
    try:
        policy = os.sched_getscheduler(tid)
        return policy, os.sched_getparam(tid).sched_priority, os.getpriority(os.PRIO_PROCESS, tid)
    except (OSError, AttributeError):
        return None


def _set_thread_class(tid: int, cls: tuple[int, int, int]) -> None:
    policy, priority, nice = cls
    with contextlib.suppress(OSError, AttributeError):
        os.sched_setscheduler(tid, policy, os.sched_param(priority))
    with contextlib.suppress(OSError, AttributeError):
        os.setpriority(os.PRIO_PROCESS, tid, nice)


@contextlib.contextmanager
def realtime_scope(enabled: bool = True) -> Iterator[str]:
    """A bounded real-time job (`cosim check-lever`): the calling thread in SCHED_RR, and the
    process's Zenoh threads (those it has and those it starts meanwhile) below it; on exit each
    of them is put back in the class and niceness it had before, and a thread started
    meanwhile in the calling thread's former one. Yields what was granted ("rr", "nice" or "", see
    raise_priority); `enabled=False` asks for nothing and changes nothing."""
    if not enabled:
        yield ""
        return
    ident, me = threading.get_ident(), threading.get_native_id()
    saved, was_rr = _SAVED.pop(ident, None), ident in _RR_THREADS  # a caller's own raise
    before = {tid: c for tid in _thread_ids() if (c := _thread_class(tid)) is not None}
    mine = before.get(me, (os.SCHED_OTHER, 0, 0))
    granted = raise_priority(realtime=True, others_rr=True)
    try:
        yield granted
    finally:
        with _CLASS_LOCK:
            _SAVED.pop(ident, None)
            _RR_THREADS.discard(ident)
            _DEMOTED.discard(ident)
            if saved is not None:
                _SAVED[ident] = saved
            if was_rr:
                _RR_THREADS.add(ident)
        # put back: the caller, Zenoh's threads, and the threads started meanwhile (the
        # caller's, in its class; Zenoh's, in theirs); the program's other threads were not
        # moved, and any change they made meanwhile is theirs
        moved = {me, *zenoh_threads()}
        done: set[int] = set()
        for _ in range(5):  # again for threads started meanwhile by a thread not yet put back
            todo = [t for t in _thread_ids() if t not in done and (t in moved or t not in before)]
            if not todo:
                break
            for tid in todo:
                _set_thread_class(tid, before.get(tid, mine))
                done.add(tid)


class PriorityLease:
    """Real-time priority only while a loop is live: `renew()` from the loop's thread each
    step raises its priority (the first time) and keeps it; a watchdog thread puts it back
    in the ordinary class once no step came for `idle_s` (a finished or failed run, an
    exception that skipped close()), so the loop's thread never keeps SCHED_RR by accident.
    Zenoh's threads stay below it (RR_OTHERS_PRIORITY) until the process ends: they serve
    every session of the process, the next loop's too, and their work is bounded by the
    messages; they start no process (`realtime_scope` puts them back, for a bounded job)."""

    def __init__(self, idle_s: float = 1.0) -> None:
        self.idle_s = idle_s
        self.granted = ""
        self._native: int | None = None
        self._last = 0.0
        self._others_at = 0.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._watchdog: threading.Thread | None = None

    def renew(self) -> None:
        now = time.monotonic()
        self._last = now
        if self.granted == "rr" and now - self._others_at > 1.0:
            # threads Zenoh started since (a new peer's link) join the real-time class too
            self._others_at = now
            _nice_other_threads(-5, rr=True)
        if self._native is None:
            if self._watchdog is None:  # started first: it keeps the caller's class, not RR
                self._watchdog = threading.Thread(target=self._watch, daemon=True, name="rt-lease")
                self._watchdog.start()
            with self._lock:
                self.granted = raise_priority(realtime=True, others_rr=True)
                self._native = threading.get_native_id()
                self._tid = threading.get_ident()

    def _watch(self) -> None:
        while not self._stop.wait(self.idle_s / 4):
            if self._native is not None and time.monotonic() - self._last > self.idle_s:
                self.release()

    def release(self) -> None:
        with self._lock, _CLASS_LOCK:
            native, self._native = self._native, None
            if native is None:
                return
            _RR_THREADS.discard(self._tid)
            _DEMOTED.discard(self._tid)
            saved = _SAVED.pop(self._tid, None)
            if saved is not None:
                _set_ordinary(saved[1], _ordinary_policy(saved), native)
            else:
                with contextlib.suppress(OSError, AttributeError):
                    os.sched_setscheduler(native, os.SCHED_OTHER, os.sched_param(0))

    def close(self) -> None:
        self.release()
        self._stop.set()


REALTIME_SPIN_NORM = 0.02
"""The real-time host's and lever's pacer spin, of a period (`Pacer(spin_norm=...)`): the
default tenth spun 10 % of a core each at x10 (session 30's profile)."""


class Pacer:
    """Paces a loop at `period_s` on the wall clock: sleep, then busy-wait the last `spin_s`.

    Deadlines are absolute (start + k * period), so a late step (a 2-4 ms stall of this
    virtual machine) is caught up by the next ones instead of shifting all that follow; a
    stall longer than `max_behind_s` resynchronises (the missed steps are counted, not burst).
    `wait()` returns the lateness of the step it released, in seconds. The default spin,
    0.5 ms (at most a tenth of the period), covers Linux's sleep overshoot (~0.05-0.1 ms) at
    10 % of a core at 200 Hz; a longer spin only burns CPU the other processes need.
    `spin_norm` caps the spin at that fraction of the period (the real-time host and lever
    give 0.02: at x10 their 1 ms and 0.5 ms periods spun 10 % of a core each); `set_period`
    changes the period and the spin with it (a speed change).

    A loop in SCHED_RR whose body takes more than half its periods (`busy_norm`, a moving
    average of the thread's own CPU time a period) is demoted to the ordinary class, so that a
    saturated loop cannot hold a core; it goes back to SCHED_RR once its load falls under a
    quarter (`demotions` counts them). CPU time, not wall time: a body preempted or waiting
    for the GIL is not busy (measured on wall time, a few stalls under two CPU hogs demoted
    the x10 host in 3 of 8 runs for good, and the hogs then held it to x5-x7).
    """

    def __init__(
        self,
        period_s: float,
        spin_s: float = 0.0005,
        max_behind_s: float = 0.1,
        spin_norm: float = 0.1,
    ) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s={period_s!r}: must be > 0")
        self._spin_max_s = spin_s
        self.spin_norm = spin_norm
        self.period_s = period_s
        self.spin_s = min(spin_s, period_s * spin_norm)
        self.max_behind_s = max_behind_s
        self.k = 0
        self.skipped = 0
        self.lateness_s: list[float] = []
        self.busy_norm = 0.0
        """Moving average of the fraction of a period the loop body takes (its CPU time)."""
        self.demoted = False
        """The loop was demoted at least once (`demotions`: how many times)."""
        self.demotions = 0
        self._t0 = time.perf_counter()
        self._released: float | None = None
        self._released_cpu = 0.0
        self.watch = SpeedWatch()
        """The loop's speed reached (its owner feeds it the simulated time: `watch.update`)."""

    def set_period(self, period_s: float) -> None:
        """A new period (and its spin), the deadlines started anew (`reset`)."""
        if not period_s > 0:
            raise ValueError(f"period_s={period_s!r}: must be > 0")
        self.period_s = period_s
        self.spin_s = min(self._spin_max_s, period_s * self.spin_norm)
        self.reset()

    def reset(self) -> None:
        """Start the deadlines anew (after a pause, a new period): the speed window too."""
        self.k = 0
        self._t0 = time.perf_counter()
        self.watch.reset()

    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self._t0

    def wait(self) -> float:
        self.k += 1
        deadline = self._t0 + self.k * self.period_s
        now = time.perf_counter()
        if self._released is not None:
            busy = min((time.thread_time() - self._released_cpu) / self.period_s, 1.0)
            self.busy_norm += 0.02 * (busy - self.busy_norm)
            tid = threading.get_ident()
            if self.busy_norm > 0.5 and tid in _RR_THREADS:
                _demote()  # a saturated loop must not hold a core in the real-time class
                _DEMOTED.add(tid)
                self.demoted = True
                self.demotions += 1
            elif tid in _DEMOTED and self.busy_norm < 0.25:
                with _CLASS_LOCK:  # still raised (not put back by its owner meanwhile)
                    if tid in _SAVED and _promote():
                        _DEMOTED.discard(tid)
        if deadline - now > self.spin_s:
            time.sleep(deadline - now - self.spin_s)
        while True:
            now = time.perf_counter()
            if now >= deadline:
                break
        late = now - deadline
        if late > self.max_behind_s:
            missed = int(late // self.period_s)
            self.skipped += missed
            self.k += missed
        self.lateness_s.append(late)
        if len(self.lateness_s) > 200_000:
            del self.lateness_s[:100_000]
        self._released = time.perf_counter()
        self._released_cpu = time.thread_time()
        return late

    def stats(self) -> dict[str, float | int]:
        lat = np.asarray(self.lateness_s) * 1e3
        if lat.size == 0:
            return {"steps": 0, "skipped": self.skipped}
        return {
            **self.watch.stats(),
            "steps": int(lat.size),
            "skipped": self.skipped,
            "lateness_p50_ms": round(float(np.percentile(lat, 50)), 3),
            "lateness_p99_ms": round(float(np.percentile(lat, 99)), 3),
            "lateness_max_ms": round(float(lat.max()), 3),
            "busy_norm": round(self.busy_norm, 3),
            "demotions": self.demotions,
        }


class SpeedWatch:
    """Whether a real-time run holds its speed factor: the speed reached (simulated seconds a
    wall second) over windows of `window_s` of wall time. `update(sim_s, speed)` returns the
    speed reached when a window ends below `hold_norm` x speed and it was not said yet (or it
    changed by more than a fifth since), else None: a run that cannot keep up says so at once,
    with what it reached, and slows down (the Pacer resynchronises instead of bursting)."""

    def __init__(self, window_s: float = 2.0, hold_norm: float = 0.95) -> None:
        self.window_s = window_s
        self.hold_norm = hold_norm
        self.reached: float | None = None
        """The speed reached over the last whole window."""
        self.lowest: float | None = None
        self.reported: float | None = None
        self._start: tuple[float, float] | None = None

    def reset(self) -> None:
        """Forget the window (a pause, a speed change)."""
        self._start = None

    def update(self, sim_s: float, speed: float) -> float | None:
        now = time.perf_counter()
        if self._start is None:
            self._start = (now, sim_s)
            return None
        wall0, sim0 = self._start
        if now - wall0 < self.window_s:
            return None
        reached = (sim_s - sim0) / (now - wall0)
        self._start = (now, sim_s)
        self.reached = reached
        self.lowest = reached if self.lowest is None else min(self.lowest, reached)
        if reached >= self.hold_norm * speed:
            self.reported = None
            return None
        if self.reported is not None and abs(reached - self.reported) <= 0.2 * self.reported:
            return None
        self.reported = reached
        return reached

    def stats(self) -> dict[str, float]:
        """The lowest speed a window reached (only if some window ended)."""
        return {} if self.lowest is None else {"speed_reached_lowest": round(self.lowest, 3)}
