"""`Bus`: a session with the run's keys and counters, the one object a process uses for the bus.

Every reader decodes with `cosim.contracts.messages.decode`: a payload that does not decode is
counted under its key with the reason and logged (at most once a second a key), never raised.
Sessions are always closed: use `with open_bus(cfg) as bus:` (a process with a live callback
subscriber otherwise hangs at exit).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any, TypeVar

import msgspec
import zenoh

from cosim.bus.config import BusConfig, open_session
from cosim.bus.liveliness import LivelinessWatch
from cosim.bus.pubsub import (
    _JSON,
    CallbackReader,
    LatestReader,
    PollReader,
    Publisher,
    QueueReader,
    T,
    _Reader,
)
from cosim.bus.stats import BusStats
from cosim.contracts import messages
from cosim.contracts.keys import keys

R = TypeVar("R", bound="_Reader[Any]")

log = logging.getLogger("cosim.bus")

# ------------------------------------------------------------------------------------- Bus


class Bus:
    """A session with the run's keys and counters: the one object a process uses for the bus.

    `with open_bus(cfg) as bus:` closes the session (and every declaration) on exit. The four
    readers (`on_message`, `latest`, `queue`, `poller`) are one class a way of reading
    (cosim.bus.pubsub).
    """

    def __init__(self, cfg: BusConfig, session: zenoh.Session | None = None) -> None:
        self.cfg = cfg
        self.keys = keys(cfg.run)
        self.stats = BusStats()
        self.session = session if session is not None else open_session(cfg)
        self._tokens: list[zenoh.LivelinessToken] = []
        self._readers: list[_Reader[Any]] = []

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if not self.session.is_closed():
            self.session.close()

    def finish_readers(self, timeout_s: float = 2.0) -> bool:
        """Stop reading: undeclare every reader of this bus and wait, `timeout_s` in all,
        until each has decoded and counted every sample Zenoh had taken in for it (a
        callback's own thread goes on through its queue after the undeclare). A process calls
        it before it reports its counts at its end, so that they hold what arrived before:
        the counts of a key read on one thread are complete even when the answer to a
        message put behind them came on another. False: a reader was still busy."""
        deadline = time.monotonic() + timeout_s
        for reader in self._readers:  # all stop at once, then each is waited for
            reader.undeclare()
        done = True
        for reader in self._readers:
            done = reader.drained(max(0.0, deadline - time.monotonic())) and done
        return done

    def _track(self, reader: R) -> R:
        self._readers.append(reader)
        return reader

    def publisher(
        self,
        key: str,
        kind: type[T],
        *,
        reliable: bool = False,
        observers_only: bool = False,
        remote_only: bool = False,
        express: bool = True,
    ) -> Publisher[T]:
        """`observers_only`: skip the put while no subscriber matches (see Publisher);
        `remote_only`: to other sessions only (this session's own subscribers never see it);
        `express=False`: Zenoh may carry the message in one batch (one write, one wake-up of
        the receiver) with the messages put right after it on the same link (its adaptive
        batching, at most 1 ms, only while the link's writer is behind); express (the default)
        sends each message in a batch of its own."""
        return Publisher(
            self.session,
            key,
            kind,
            self.stats,
            reliable=reliable,
            observers_only=observers_only,
            remote_only=remote_only,
            express=express,
        )

    def on_message(
        self,
        key: str,
        kind: type[T],
        callback: Callable[[T, str], None],
        *,
        remote_only: bool = False,
        stats_key: Callable[[str], str] | None = None,
        direct: bool = False,
    ) -> CallbackReader[T]:
        """Every valid message on `key` to `callback(msg, key)`, on a thread of Zenoh's;
        `remote_only`: from other sessions only (the same for every reader below);
        `stats_key`: the key a sample is counted under (cosim.bus.pubsub._Reader);
        `direct`: on Zenoh's network thread itself, no thread hand-off (CallbackReader)."""
        return self._track(
            CallbackReader(
                self.session,
                key,
                kind,
                self.stats,
                callback,
                remote_only=remote_only,
                stats_key=stats_key,
                direct=direct,
            )
        )

    def latest(self, key: str, kind: type[T], *, remote_only: bool = False) -> LatestReader[T]:
        """The newest valid message on `key` (`latest()`, `last`, `age_s()`), never blocking."""
        return self._track(
            LatestReader(self.session, key, kind, self.stats, remote_only=remote_only)
        )

    def queue(
        self, key: str, kind: type[T], size: int, *, remote_only: bool = False
    ) -> QueueReader[T]:
        """Every valid message on `key` in arrival order (`get(timeout_s)`), at most `size`
        waiting."""
        return self._track(
            QueueReader(self.session, key, kind, self.stats, size, remote_only=remote_only)
        )

    def poller(
        self, key: str, kind: type[T], fifo: int, *, remote_only: bool = False
    ) -> PollReader[T]:
        """The samples on `key` wait undecoded in a FIFO of `fifo`; `poll()` decodes the next
        one on the caller's thread, `latest()` all that wait (the paced loops' readers: the
        lockstep host's wait for the reply, the real-time link's and lever's reads)."""
        return self._track(
            PollReader(self.session, key, kind, self.stats, fifo, remote_only=remote_only)
        )

    def token(self, who: str) -> zenoh.LivelinessToken:
        """Declare this process's liveliness token `alive/<who>` (gone when the session closes)."""
        tok = self.session.liveliness().declare_token(self.keys.alive(who))
        self._tokens.append(tok)
        return tok

    def watch(
        self, who: str, on_change: Callable[[str, bool], None] | None = None
    ) -> LivelinessWatch:
        """Watch `alive/<who>` ("*" for everyone)."""
        return LivelinessWatch(self.session, self.keys.alive(who), on_change)

    def present(self, who: str, timeout_s: float = 0.5) -> bool:
        """Is a liveliness token `alive/<who>` held by any session this one reaches? (A query:
        tokens of the same key from several sessions answer as one, so this tells "someone",
        never "how many".)"""
        try:
            replies = self.session.liveliness().get(self.keys.alive(who), timeout=timeout_s)
            return any(r.ok is not None for r in replies)
        except zenoh.ZError:
            return False

    def queryable(self, key: str, reply: Callable[[], msgspec.Struct]) -> Any:
        """Answer queries on `key` with `reply()` encoded as JSON."""

        def on_query(query: zenoh.Query) -> None:
            try:
                query.reply(key, messages.encode(reply()), encoding=_JSON)
            except Exception:
                log.exception("queryable %s failed", key)

        return self.session.declare_queryable(key, on_query)

    def query(self, key: str, kind: type[T], timeout_s: float = 1.0) -> list[T]:
        """Query `key`; the valid answers decoded as `kind` (invalid ones are counted)."""
        out: list[T] = []
        for reply in self.session.get(key, timeout=timeout_s):
            ok = reply.ok
            if ok is None:
                self.stats.rejected(key, "error reply")
                continue
            try:
                out.append(messages.decode(kind, ok.payload.to_bytes()))
                self.stats.received(key)
            except messages.DecodeError as exc:
                self.stats.rejected(key, str(exc))
        return out


def open_bus(cfg: BusConfig) -> Bus:
    return Bus(cfg)
