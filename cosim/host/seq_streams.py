"""How many publishers feed a stream, told from the messages' `seq` alone.

The narrow check of the real-lever path (docs/lever-protocol.md: one device and one scene
sender a run): a device on zenoh-pico sends no Zenoh source information, and two sessions'
liveliness tokens of the same key answer as one, but every publisher numbers its messages
+1 a message. Two publishers on one key show as two interleaved seq sequences (174, 61, 175,
62 ...). The generic one-source gate of the bus (issue 15: by Zenoh source id, refusing the
second source) is meant to take this over where it applies; this class only counts.

Each message continues the stream whose last seq it follows (`last < seq <= last + max_gap`,
the nearest one) or starts a new stream; a stream silent for `idle_s` is over. A restarted
publisher (seq from 0 again, the old stream silent from then on) is one source, not two: two
sources are counted only when an older stream goes on after a newer one has started.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(slots=True)
class _Stream:
    first_s: float
    last_s: float
    seq: int


class SeqStreams:
    """Thread-safe: `see(seq)` from Zenoh's thread, the counts from anyone."""

    def __init__(
        self,
        idle_s: float = 0.5,
        max_gap: int = 1000,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.idle_s = idle_s
        self.max_gap = max_gap
        self._clock = clock
        self._lock = threading.Lock()
        self._streams: list[_Stream] = []
        self._interleaved_s = -1e18
        self.max_sources = 0
        """The most sources seen at once (0: no message yet)."""
        self.interleavings = 0
        """Messages that continued an older stream after a newer one had started."""

    def see(self, seq: int) -> None:
        now = self._clock()
        with self._lock:
            live = [s for s in self._streams if now - s.last_s <= self.idle_s]
            best = None
            for s in live:
                if s.seq < seq <= s.seq + self.max_gap and (best is None or s.seq > best.seq):
                    best = s
            if best is None:
                best = _Stream(now, now, seq)
                live.append(best)
            else:
                best.last_s, best.seq = now, seq
                if any(s is not best and s.first_s > best.first_s for s in live):
                    self.interleavings += 1
                    self._interleaved_s = now
            self._streams = live
            self.max_sources = max(self.max_sources, self._count(now))

    def _count(self, now: float) -> int:
        live = [s for s in self._streams if now - s.last_s <= self.idle_s]
        if not live:
            return 0
        return len(live) if now - self._interleaved_s <= self.idle_s else 1

    def sources(self) -> int:
        """Publishers feeding the stream now (two or more while they interleave)."""
        with self._lock:
            return self._count(self._clock())
