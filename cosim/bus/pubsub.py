"""Typed publishers and readers: every sample decoded, invalid ones counted.

One reader class a way of reading: `CallbackReader` (every message to a function, on Zenoh's
thread), `LatestReader` (the newest value, without blocking), `QueueReader` (every message in
order, blocking) and `PollReader` (Zenoh's FIFO, decoded on the caller's thread). `LatestValue`
is the newest-value slot a callback can also feed."""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import msgspec
import zenoh

from cosim.bus.stats import BusStats
from cosim.contracts import messages

log = logging.getLogger("cosim.bus")

# -------------------------------------------------------------------------- publish, read

T = TypeVar("T", bound=msgspec.Struct)
_JSON = zenoh.Encoding.APPLICATION_JSON
_PUT = zenoh.SampleKind.PUT
_encode = messages.encode
_decode_msg = messages.decode
_replace = msgspec.structs.replace


class Publisher(Generic[T]):
    """Publishes messages of one type on one key, filling `seq` (+1 a message) and `t_s`."""

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        kind: type[T],
        stats: BusStats,
        *,
        reliable: bool = False,
        observers_only: bool = False,
        remote_only: bool = False,
        express: bool = True,
    ) -> None:
        self.key = key
        self.kind = kind
        self.seq = 0
        self.skipped = 0
        """Messages not sent because no subscriber matched (observers_only)."""
        self._stats = stats
        self._stamped = "seq" in kind.__struct_fields__
        """The type has `seq` and `t_s` (every Msg): put fills them in."""
        cc = zenoh.CongestionControl.BLOCK if reliable else zenoh.CongestionControl.DROP
        self._pub = session.declare_publisher(
            key,
            encoding=_JSON,
            congestion_control=cc,
            express=express,
            allowed_destination=zenoh.Locality.REMOTE if remote_only else None,
        )
        self._matched = True
        self._listener = None
        if observers_only:
            # a stream only observers read (the web view): not encoded or sent while nobody
            # subscribes (a put costs ~20 us of a lockstep step's ~300 us)
            self._matched = bool(self._pub.matching_status.matching)  # type: ignore[attr-defined]  # zenoh's stub: bool
            self._listener = self._pub.declare_matching_listener(self._on_matching)

    def _on_matching(self, status: Any) -> None:
        self._matched = bool(status.matching)

    def put(self, msg: T, t_s: float | None = None) -> T:
        """Publish `msg` with the next seq (and `t_s` if given); return the message as sent."""
        if not isinstance(msg, self.kind):
            raise TypeError(f"{self.key} carries {self.kind.__name__}, not {type(msg).__name__}")
        seq = self.seq
        self.seq = seq + 1
        if not self._matched:
            self.skipped += 1
            return msg
        if self._stamped:
            msg = _replace(msg, seq=seq) if t_s is None else _replace(msg, seq=seq, t_s=t_s)
        self._pub.put(_encode(msg))
        self._stats.published(self.key)
        return msg

    @property
    def matched(self) -> bool:
        """Some subscriber matched at the last matching change (observers_only; else True):
        cheap, unlike `matching`, which asks Zenoh."""
        return self._matched

    @property
    def matching(self) -> bool:
        """True when some subscriber on the bus matches this key (Zenoh's matching status)."""
        try:
            return bool(self._pub.matching_status.matching)  # type: ignore[attr-defined]  # zenoh's stub: bool
        except zenoh.ZError:
            return False

    def wait_matching(self, timeout_s: float = 5.0) -> bool:
        """Wait until a subscriber matches (messages put before that are lost)."""
        deadline = time.monotonic() + timeout_s
        while not self.matching:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.005)
        return True

    def put_raw(self, payload: bytes) -> None:
        """Publish raw bytes (tests and fuzzing only)."""
        self._pub.put(payload)
        self._stats.published(self.key)

    def undeclare(self) -> None:
        with contextlib.suppress(zenoh.ZError):
            self._pub.undeclare()


class _Reader(Generic[T]):
    """What every reader shares: one declared Zenoh subscriber on one key (or key expression),
    decoding every sample as `kind`, counting the valid ones in `stats` and rejecting the
    invalid ones there under the sample's key (they never reach the reader).
    `remote_only`: only samples from other sessions, never this session's own publications.
    `stats_key(key)`: the key to count a sample under (a key expression's reader maps the keys
    it does not know to one, so that a flood of names makes no counter a name: issue 15)."""

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        kind: type[T],
        stats: BusStats,
        handler: Any,
        remote_only: bool,
        stats_key: Callable[[str], str] | None = None,
    ) -> None:
        self.key = key
        self.kind = kind
        self._stats = stats
        self._stats_key = stats_key
        origin = zenoh.Locality.REMOTE if remote_only else None
        self._sub = session.declare_subscriber(key, handler, allowed_origin=origin)

    def _decode(self, sample: zenoh.Sample, key: str) -> T | None:
        """The sample (arrived on `key`) as a message, or None (counted as rejected)."""
        if self._stats_key is not None:
            key = self._stats_key(key)
        if sample.kind != _PUT:
            self._stats.rejected(key, "DELETE sample (no payload)")
            return None
        try:
            msg = _decode_msg(self.kind, sample.payload.to_bytes())
        except messages.DecodeError as exc:
            self._stats.rejected(key, str(exc) or "undecodable")
            return None
        self._stats.received(key)
        return msg

    def undeclare(self) -> None:
        with contextlib.suppress(zenoh.ZError):
            self._sub.undeclare()

    def drained(self, timeout_s: float) -> bool:
        """After `undeclare`: wait until every sample Zenoh had taken in for this reader has
        been decoded and counted; False if that took longer than `timeout_s`. Here at once:
        nothing is decoded on Zenoh's side (a callback reader's thread is: CallbackReader)."""
        return True


class LatestValue(Generic[T]):
    """A thread-safe slot for the newest message: `put` (a reader's callback, on Zenoh's
    thread) stores it; `latest()` returns what came since the last call (or None), `last` is
    the newest ever and `age_s()` how long ago it came."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._new: T | None = None
        self.last: T | None = None
        self.last_rx_s: float | None = None
        """time.monotonic() when `last` arrived."""

    def put(self, msg: T, key: str = "") -> None:
        with self._lock:
            self.last, self.last_rx_s, self._new = msg, time.monotonic(), msg

    def latest(self) -> T | None:
        """The newest message since the last call, or None."""
        with self._lock:
            newest, self._new = self._new, None
        return newest

    def age_s(self) -> float | None:
        """Seconds since the newest message arrived (None: never)."""
        return None if self.last_rx_s is None else time.monotonic() - self.last_rx_s


class CallbackReader(_Reader[T]):
    """Every valid message to `callback(msg, key)`, on a thread of Zenoh's.

    Every sample is decoded on arrival, so that every invalid one is counted (a Zenoh
    RingChannel would drop samples unseen, and a dropped invalid payload could not be
    counted). Keep the callback short: it holds up the dispatch of every other sample; an
    exception in it is logged, never raised into Zenoh.

    By default zenoh-python runs a Python callback in a Python thread of its own, which
    Zenoh's network thread hands every sample to (`zenoh.handlers.Callback(indirect=True)`):
    one thread wake-up a message. `direct=True` runs it on the network thread itself
    (`indirect=False`): no hand-off, but the callback then holds up that thread's other
    samples and peers (the lockstep lever's request, answered in tens of microseconds)."""

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        kind: type[T],
        stats: BusStats,
        callback: Callable[[T, str], None],
        *,
        remote_only: bool = False,
        stats_key: Callable[[str], str] | None = None,
        direct: bool = False,
    ) -> None:
        self._cb = callback
        self._drained = threading.Event()
        """Set by the handler's drop: Zenoh calls it after the callback's last sample."""
        handler = zenoh.handlers.Callback(self._on_sample, self._on_drop, indirect=not direct)
        super().__init__(session, key, kind, stats, handler, remote_only, stats_key)

    def _on_drop(self) -> None:
        self._drained.set()

    def drained(self, timeout_s: float) -> bool:
        """After `undeclare`: wait until the callback's thread has gone through every sample
        it held (it goes on after the undeclare); False if that took longer than
        `timeout_s`."""
        return self._drained.wait(timeout_s)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            key = str(sample.key_expr)
            msg = self._decode(sample, key)
            if msg is not None:
                self._cb(msg, key)
        except Exception:  # never let a reader's bug kill Zenoh's dispatch thread
            log.exception("subscriber callback on %s failed", self.key)


class LatestReader(CallbackReader[T]):
    """The newest valid message as a latest value (`LatestValue`): `latest()` returns what came
    since the last call (or None) without blocking, `last` the newest ever, `age_s()` its age."""

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        kind: type[T],
        stats: BusStats,
        *,
        remote_only: bool = False,
    ) -> None:
        self._slot: LatestValue[T] = LatestValue()
        super().__init__(session, key, kind, stats, self._slot.put, remote_only=remote_only)

    @property
    def last(self) -> T | None:
        return self._slot.last

    def latest(self) -> T | None:
        return self._slot.latest()

    def age_s(self) -> float | None:
        return self._slot.age_s()


class QueueReader(CallbackReader[T]):
    """Every valid message in arrival order: `get(timeout_s)` blocks for the next one. A full
    queue drops the message and counts it as rejected ("reader queue full")."""

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        kind: type[T],
        stats: BusStats,
        size: int,
        *,
        remote_only: bool = False,
    ) -> None:
        self._queue: queue.Queue[T] = queue.Queue(size)
        super().__init__(session, key, kind, stats, self._put, remote_only=remote_only)

    def _put(self, msg: T, key: str) -> None:
        try:
            self._queue.put_nowait(msg)
        except queue.Full:
            self._stats.rejected(key, "reader queue full (dropped)")

    def get(self, timeout_s: float | None = None) -> T | None:
        """The next valid message, or None after `timeout_s`."""
        try:
            return self._queue.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def drain(self) -> None:
        """Drop everything queued."""
        while True:
            try:
                self._queue.get_nowait()
            except queue.Empty:
                return


READ_MAX = 1024
"""A paced loop's cap on one read of a key (`PollReader.latest(READ_MAX)`, `drain(.., READ_MAX)`):
a peer flooding the key cannot hold the loop; the rest wait for its next read (1,000 a second
is the host's request rate at x10). The real-time host's link and `cosim lever` both use it."""


class PollReader(_Reader[T]):
    """The samples wait in Zenoh's own FIFO channel of `fifo` samples, undecoded, and `poll()`
    decodes the next valid one on the caller's thread, or returns None at once.

    No Python code runs on Zenoh's thread, so a reader that spins on `poll()` while holding
    the GIL gets a sample a few microseconds after it arrived; this is the lockstep host's wait
    for the lever's reply (cosim.host.links.LockstepLink). Samples are counted when they are
    polled; a full channel makes the sender wait, so none is lost."""

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        kind: type[T],
        stats: BusStats,
        fifo: int,
        *,
        remote_only: bool = False,
    ) -> None:
        self.last: T | None = None
        self.last_rx_s: float | None = None
        """time.monotonic() when `last` was polled."""
        channel: Any = zenoh.handlers.FifoChannel(fifo)
        super().__init__(session, key, kind, stats, channel, remote_only)

    def poll(self) -> T | None:
        """The next valid message waiting, or None at once (invalid ones on the way are
        counted and skipped)."""
        try_recv = self._sub.try_recv
        while True:
            try:
                sample = try_recv()
            except zenoh.ZError:  # undeclared, or the session closed
                return None
            if sample is None:
                return None
            msg = self._decode(sample, str(sample.key_expr))
            if msg is not None:
                self.last, self.last_rx_s = msg, time.monotonic()
                return msg

    def drain(self, handle: Callable[[T], None], max_n: int) -> None:
        """Up to `max_n` valid messages waiting, in order, each to `handle` (invalid ones on
        the way are counted and skipped)."""
        for _ in range(max_n):
            if (msg := self.poll()) is None:
                return
            handle(msg)

    def latest(self, max_n: int | None = None) -> T | None:
        """The messages waiting (at most `max_n` valid ones; None: all), decoded and counted;
        the newest valid one read, or None when none waited (a loop's newest value, read on its
        own thread: `last`, `age_s()`). A paced loop passes a cap, so that a peer flooding its
        key cannot hold it; the rest waits for its next read."""
        newest = None
        n = 0
        while (max_n is None or n < max_n) and (msg := self.poll()) is not None:
            newest = msg
            n += 1
        return newest

    def age_s(self) -> float | None:
        """Seconds since `last` was polled (None: never)."""
        return None if self.last_rx_s is None else time.monotonic() - self.last_rx_s

    def undeclare(self) -> None:
        """What still waits is decoded and counted first: an undeclared subscriber's channel
        gives nothing more (zenoh-python 1.x: its buffered samples are dropped with it)."""
        self.latest()
        super().undeclare()
