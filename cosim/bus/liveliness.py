"""Liveliness: who is on the bus (alive/<who> tokens), watched."""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable

import zenoh

log = logging.getLogger("cosim.bus")

# ------------------------------------------------------------------------------- liveliness


class LivelinessWatch:
    """Watches liveliness tokens under a key expression: who is alive, when they left.

    `alive(key)` / `any_alive`, `wait_alive(timeout_s)`, `lost_count` (DELETEs seen), and an
    optional `on_change(key, alive)` callback (on Zenoh's dispatch thread).
    """

    def __init__(
        self,
        session: zenoh.Session,
        key_expr: str,
        on_change: Callable[[str, bool], None] | None = None,
    ) -> None:
        self.key_expr = key_expr
        self._on_change = on_change
        self._lock = threading.Condition()
        self._alive: dict[str, float] = {}
        self.lost_count = 0
        self.joined_count = 0
        self.last_lost_s: float | None = None
        """time.monotonic() of the last DELETE."""
        self._sub = session.liveliness().declare_subscriber(key_expr, self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        now = time.monotonic()
        up = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            if up:
                self._alive[key] = now
                self.joined_count += 1
            else:
                self._alive.pop(key, None)
                self.lost_count += 1
                self.last_lost_s = now
            self._lock.notify_all()
        if self._on_change is not None:
            try:
                self._on_change(key, up)
            except Exception:
                log.exception("liveliness callback on %s failed", key)

    def alive(self, key: str | None = None) -> bool:
        with self._lock:
            return bool(self._alive) if key is None else key in self._alive

    @property
    def any_alive(self) -> bool:
        return self.alive()

    def alive_keys(self) -> list[str]:
        with self._lock:
            return sorted(self._alive)

    def wait_alive(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while not self._alive:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._lock.wait(left)
            return True

    def wait_lost(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while self._alive:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._lock.wait(left)
            return True

    def undeclare(self) -> None:
        with contextlib.suppress(zenoh.ZError):
            self._sub.undeclare()
