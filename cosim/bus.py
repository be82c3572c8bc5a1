"""The Zenoh bus: configuration, keys, typed publishers and subscribers, liveliness.

The only module of `cosim` that talks to Zenoh (with `lever/node.py` and `web/`, which build on
it). Defaults keep everything on loopback: peer mode, explicit `tcp/127.0.0.1` endpoints,
multicast scouting off, a 500 ms link lease so that a hung peer is noticed within a second.
A Zenoh JSON5 config file replaces these defaults for a lab network (several machines, a
router, access control); options given explicitly still override it.

Every subscriber decodes with `cosim.messages.decode`: a payload that does not decode is
counted under its key with the reason and logged (at most once a second a key), never raised.
`BusStats.snapshot()` gives the counters (for `cosim run --json`'s `bus` field and the web
view's bus health).

Sessions are always closed: use `with open_bus(cfg) as bus:` (a process with a live callback
subscriber otherwise hangs at exit).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import queue
import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, Literal, TypeVar

import msgspec
import zenoh

from cosim import messages
from cosim.errors import UserError, require

log = logging.getLogger("cosim.bus")

Mode = Literal["peer", "client", "router"]
MODES: tuple[str, ...] = ("peer", "client", "router")

DEFAULT_PORT = 7447
"""Zenoh's customary port; the host listens on it by default, the lever connects to it."""
DEFAULT_ENDPOINT = f"tcp/127.0.0.1:{DEFAULT_PORT}"
LOOPBACK_ANY_PORT = "tcp/127.0.0.1:0"
"""Where a peer listens when no endpoint is given: loopback, a port the OS picks."""
DEFAULT_LEASE_MS = 500
"""Link lease: a peer silent this long is dropped (Zenoh's default is 10 s; 500 ms measured
~380 ms to notice a SIGSTOPped process here, see LIBRARY-NOTES)."""
CONFIG_ENV = "COSIM_ZENOH_CONFIG"
"""Environment variable naming a Zenoh JSON5 config file, used when no --config is given."""
DEFAULT_KEEP_ALIVE = 4
"""Keep-alive messages a lease (Zenoh's default)."""

_RUN_RE = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")
_ENDPOINT_RE = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$")


@dataclass(frozen=True, slots=True)
class BusConfig:
    """How a process joins the bus. `None` means: the default, or what the config file says."""

    run: str = "default"
    """Run id: every key lives under `flightdeck/<run>/`."""
    mode: Mode | None = None
    """peer (default), client (needs a router or peer to connect to) or router."""
    listen: tuple[str, ...] = ()
    """Endpoints to listen on, e.g. ("tcp/127.0.0.1:7447",); empty: loopback, any port."""
    connect: tuple[str, ...] = ()
    """Endpoints to connect to (other machines: their tcp/<ip>:<port>)."""
    lease_ms: int | None = None
    """Link lease in ms (default DEFAULT_LEASE_MS; Zenoh's own default is 10000)."""
    keep_alive: int | None = None
    """Keep-alive messages a lease (default 4)."""
    multicast_scouting: bool | None = None
    """Multicast scouting (default off: it would reach every interface)."""
    config_file: str | None = None
    """A Zenoh JSON5 config file used as the base instead of the loopback defaults."""

    def __post_init__(self) -> None:
        require(bool(_RUN_RE.match(self.run)), "run", self.run, "1-64 of [A-Za-z0-9_-]")
        require(self.mode is None or self.mode in MODES, "mode", self.mode, f"one of {MODES}")
        for ep in (*self.listen, *self.connect):
            require(bool(_ENDPOINT_RE.match(ep)), "endpoint", ep, "like tcp/127.0.0.1:7447")
        require(
            self.lease_ms is None or 10 <= self.lease_ms <= 600_000,
            "lease_ms",
            self.lease_ms,
            "in [10, 600000] ms",
        )
        require(
            self.keep_alive is None or 1 <= self.keep_alive <= 100,
            "keep_alive",
            self.keep_alive,
            "in [1, 100]",
        )

    @property
    def prefix(self) -> str:
        return f"flightdeck/{self.run}"

    def zenoh_config(self) -> zenoh.Config:
        """The Zenoh config: the file (if any) or loopback defaults, then explicit options.

        Without `config_file`, the environment variable COSIM_ZENOH_CONFIG names the file (so a
        command without bus options, e.g. `cosim run`, can join a lab network's router)."""
        config_file = self.config_file or os.environ.get(CONFIG_ENV) or None
        if config_file is not None:
            path = Path(config_file)
            if not path.is_file():
                raise UserError(f"zenoh config file {config_file}: not found")
            try:
                conf = zenoh.Config.from_file(str(path))
            except Exception as exc:
                raise UserError(f"zenoh config file {config_file}: {exc}") from None
            mode = self.mode
            lease = self.lease_ms
            keep_alive = self.keep_alive
            multicast = self.multicast_scouting
            listen = list(self.listen)
        else:
            conf = zenoh.Config()
            mode = self.mode or "peer"
            lease = self.lease_ms if self.lease_ms is not None else DEFAULT_LEASE_MS
            keep_alive = self.keep_alive if self.keep_alive is not None else DEFAULT_KEEP_ALIVE
            multicast = bool(self.multicast_scouting)
            listen = list(self.listen)
            if not listen and mode != "client":
                listen = [LOOPBACK_ANY_PORT]
            # retry a connect endpoint every 0.1-0.5 s (a restarted peer is back within 1 s)
            conf.insert_json5(
                "connect/retry",
                "{period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2}",
            )
        if mode is not None:
            conf.insert_json5("mode", json.dumps(mode))
        if listen:
            conf.insert_json5("listen/endpoints", json.dumps(listen))
        if self.connect:
            conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        if multicast is not None:
            conf.insert_json5("scouting/multicast/enabled", json.dumps(multicast))
        if config_file is not None:
            _warn_if_open(conf, config_file)
        if lease is not None:
            conf.insert_json5("transport/link/tx/lease", str(int(lease)))
        if keep_alive is not None:
            conf.insert_json5("transport/link/tx/keep_alive", str(int(keep_alive)))
        return conf


def _warn_if_open(conf: zenoh.Config, source: str) -> None:
    """Say so when a config file leaves Zenoh's open defaults in place (every interface,
    multicast scouting): the file is the user's choice, but it should be a conscious one."""
    try:
        listen = json.loads(conf.get_json("listen/endpoints"))
        multicast = json.loads(conf.get_json("scouting/multicast/enabled"))
    except Exception:  # pragma: no cover - a Zenoh build without these keys
        return
    if isinstance(listen, dict) or any("[::]" in ep or "0.0.0.0" in ep for ep in listen):
        log.warning("%s: Zenoh listens on every interface (no explicit listen endpoints)", source)
    if multicast is None or multicast is True:
        log.warning("%s: multicast scouting is on (set scouting/multicast/enabled: false)", source)


def open_session(cfg: BusConfig) -> zenoh.Session:
    """Open a Zenoh session for `cfg`; use it as a context manager so it is always closed."""
    conf = cfg.zenoh_config()
    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        raise UserError(
            f"cannot open the Zenoh session ({cfg.listen or cfg.connect}): {exc}"
        ) from None


# --------------------------------------------------------------------------------------- keys


@dataclass(frozen=True, slots=True)
class Keys:
    """Every key of a run (docs/bus.md lists their types, rates and publishers)."""

    prefix: str

    @property
    def powertrain(self) -> str:
        return f"{self.prefix}/host/powertrain"

    @property
    def aircraft(self) -> str:
        return f"{self.prefix}/host/aircraft"

    @property
    def events(self) -> str:
        return f"{self.prefix}/host/events"

    @property
    def step(self) -> str:
        """Lockstep requests from the host to the lever controller (LeverStep)."""
        return f"{self.prefix}/host/step"

    @property
    def reply(self) -> str:
        """Lockstep answers from the lever controller to the host (LeverReply)."""
        return f"{self.prefix}/lever/reply"

    @property
    def intent(self) -> str:
        return f"{self.prefix}/lever/intent"

    @property
    def scene(self) -> str:
        return f"{self.prefix}/lever/scene"

    @property
    def state(self) -> str:
        return f"{self.prefix}/lever/state"

    @property
    def info(self) -> str:
        return f"{self.prefix}/lever/info"

    def cmd(self, name: str) -> str:
        return f"{self.prefix}/cmd/{name}"

    @property
    def cmd_all(self) -> str:
        return f"{self.prefix}/cmd/*"

    def alive(self, who: str) -> str:
        """Liveliness token key of `who`: "host", "lever", "device" or "web"."""
        return f"{self.prefix}/alive/{who}"

    @property
    def alive_all(self) -> str:
        return f"{self.prefix}/alive/*"


def keys(run: str = "default") -> Keys:
    require(bool(_RUN_RE.match(run)), "run", run, "1-64 of [A-Za-z0-9_-]")
    return Keys(f"flightdeck/{run}")


# ---------------------------------------------------------------------------------- counters


@dataclass
class KeyStats:
    received: int = 0
    rejected: int = 0
    published: int = 0
    last_reason: str = ""
    reasons: dict[str, int] = field(default_factory=dict)
    _last_log_s: float = -1e9
    _suppressed: int = 0


class BusStats:
    """Thread-safe counters by key: messages published, received, rejected (with reasons)."""

    LOG_INTERVAL_S = 1.0
    """At most one rejection log line a key this often; the rest are counted as suppressed."""
    MAX_REASONS = 32
    """Distinct reasons kept a key (further ones are counted under "other")."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._keys: dict[str, KeyStats] = {}

    def _get(self, key: str) -> KeyStats:
        ks = self._keys.get(key)
        if ks is None:
            ks = self._keys[key] = KeyStats()
        return ks

    def published(self, key: str) -> None:
        with self._lock:
            self._get(key).published += 1

    def received(self, key: str) -> None:
        with self._lock:
            self._get(key).received += 1

    def rejected(self, key: str, reason: str) -> None:
        reason = reason[:200]
        now = time.monotonic()
        with self._lock:
            ks = self._get(key)
            ks.received += 1
            ks.rejected += 1
            ks.last_reason = reason
            short = reason.split(" - ")[0][:80]
            if short in ks.reasons or len(ks.reasons) < self.MAX_REASONS:
                ks.reasons[short] = ks.reasons.get(short, 0) + 1
            else:
                ks.reasons["other"] = ks.reasons.get("other", 0) + 1
            if now - ks._last_log_s >= self.LOG_INTERVAL_S:
                suppressed, ks._suppressed, ks._last_log_s = ks._suppressed, 0, now
            else:
                ks._suppressed += 1
                return
        extra = f" ({suppressed} more since the last report)" if suppressed else ""
        log.warning("rejected a payload on %s: %s%s", key, reason, extra)

    def rejected_total(self) -> int:
        with self._lock:
            return sum(ks.rejected for ks in self._keys.values())

    def get(self, key: str) -> KeyStats:
        with self._lock:
            ks = self._get(key)
            return KeyStats(
                ks.received, ks.rejected, ks.published, ks.last_reason, dict(ks.reasons)
            )

    def snapshot(self) -> dict[str, Any]:
        """Plain-JSON counters: {"keys": {key: {...}}, "received", "rejected", "published"}."""
        with self._lock:
            per = {
                k: {
                    "published": ks.published,
                    "received": ks.received,
                    "rejected": ks.rejected,
                    **({"last_reason": ks.last_reason} if ks.last_reason else {}),
                }
                for k, ks in sorted(self._keys.items())
            }
        return {
            "published": sum(v["published"] for v in per.values()),
            "received": sum(v["received"] for v in per.values()),
            "rejected": sum(v["rejected"] for v in per.values()),
            "keys": per,
        }


# ------------------------------------------------------------------------ publish, subscribe

T = TypeVar("T", bound=msgspec.Struct)
_JSON = zenoh.Encoding.APPLICATION_JSON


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
    ) -> None:
        self.key = key
        self.kind = kind
        self.seq = 0
        self.skipped = 0
        """Messages not sent because no subscriber matched (observers_only)."""
        self._stats = stats
        cc = zenoh.CongestionControl.BLOCK if reliable else zenoh.CongestionControl.DROP
        self._pub = session.declare_publisher(
            key,
            encoding=_JSON,
            congestion_control=cc,
            express=True,
            allowed_destination=zenoh.Locality.REMOTE if remote_only else None,
        )
        self._matched = True
        self._listener = None
        if observers_only:
            # a stream only observers read (the web view): not encoded or sent while nobody
            # subscribes (a put costs ~20 us of a lockstep step's ~300 us)
            self._matched = bool(self._pub.matching_status.matching)
            self._listener = self._pub.declare_matching_listener(self._on_matching)

    def _on_matching(self, status: Any) -> None:
        self._matched = bool(status.matching)

    def put(self, msg: T, t_s: float | None = None) -> T:
        """Publish `msg` with the next seq (and `t_s` if given); return the message as sent."""
        if not isinstance(msg, self.kind):
            raise TypeError(f"{self.key} carries {self.kind.__name__}, not {type(msg).__name__}")
        if not self._matched:
            self.seq += 1
            self.skipped += 1
            return msg
        changes: dict[str, Any] = {"seq": self.seq}
        if t_s is not None:
            changes["t_s"] = t_s
        if "seq" in self.kind.__struct_fields__:
            msg = msgspec.structs.replace(msg, **changes)
        self.seq += 1
        self._pub.put(messages.encode(msg))
        self._stats.published(self.key)
        return msg

    @property
    def matching(self) -> bool:
        """True when some subscriber on the bus matches this key (Zenoh's matching status)."""
        try:
            return bool(self._pub.matching_status.matching)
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


class Subscriber(Generic[T]):
    """Receives and decodes messages of one type on one key (or a key expression).

    Every sample is decoded on arrival (Zenoh's dispatch thread), so that every invalid one is
    counted: a Zenoh RingChannel would drop samples unseen, and a dropped invalid payload could
    not be counted. Forms (chosen by the arguments):
      - latest value (default): one slot; `latest()` returns the newest valid message received
        since the last call (or None) without blocking, and `last` is the newest ever;
      - callback: `callback(msg, key)` on Zenoh's dispatch thread (keep it short; an exception
        in it is logged, never raised into Zenoh);
      - queue: `get(timeout_s)` blocks for the next valid message in arrival order;
      - poll (`fifo` > 0): the samples wait in Zenoh's own FIFO channel, undecoded, and
        `poll()` decodes the next valid one on the caller's thread, or returns None at once.
        No Python code runs on Zenoh's thread, so a reader that spins on `poll()` while
        holding the GIL gets a sample a few microseconds after it arrived; this is the
        lockstep host's wait for the lever's reply (cosim.links.LockstepLink). Samples are
        counted when they are polled; a full channel makes the sender wait, so none is lost.
    Invalid payloads are counted in `stats` under the sample's key and never reach the reader.
    `remote_only`: only samples from other sessions, never this session's own publications.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        kind: type[T],
        stats: BusStats,
        *,
        callback: Callable[[T, str], None] | None = None,
        queue_size: int = 0,
        ring: int | None = None,
        fifo: int = 0,
        remote_only: bool = False,
    ) -> None:
        del ring  # kept for compatibility: the latest value is one slot (see the class doc)
        self.key = key
        self.kind = kind
        self._slot_lock = threading.Lock()
        self._new: T | None = None
        self.last: T | None = None
        self.last_rx_s: float | None = None
        """time.monotonic() when `last` arrived."""
        self._stats = stats
        self._cb = callback
        self._queue: queue.Queue[T] | None = queue.Queue(queue_size) if queue_size else None
        self._fifo = fifo > 0
        origin = zenoh.Locality.REMOTE if remote_only else None
        if self._fifo:
            handler: Any = zenoh.handlers.FifoChannel(fifo)
        else:
            handler = self._on_sample
        self._sub = session.declare_subscriber(key, handler, allowed_origin=origin)

    def _decode(self, sample: zenoh.Sample) -> T | None:
        key = str(sample.key_expr)
        if sample.kind != zenoh.SampleKind.PUT:
            self._stats.rejected(key, "DELETE sample (no payload)")
            return None
        try:
            msg = messages.decode(self.kind, sample.payload.to_bytes())
        except messages.DecodeError as exc:
            self._stats.rejected(key, str(exc) or "undecodable")
            return None
        self._stats.received(key)
        return msg

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            msg = self._decode(sample)
            if msg is None:
                return
            with self._slot_lock:
                self.last, self.last_rx_s, self._new = msg, time.monotonic(), msg
            if self._queue is not None:
                try:
                    self._queue.put_nowait(msg)
                except queue.Full:
                    self._stats.rejected(str(sample.key_expr), "reader queue full (dropped)")
            if self._cb is not None:
                self._cb(msg, str(sample.key_expr))
        except Exception:  # never let a reader's bug kill Zenoh's dispatch thread
            log.exception("subscriber callback on %s failed", self.key)

    def poll(self) -> T | None:
        """Poll form: the next valid message waiting, or None at once (invalid ones on the way
        are counted and skipped)."""
        if not self._fifo:
            raise TypeError("poll() needs a Subscriber created with fifo > 0")
        try_recv = self._sub.try_recv
        while True:
            try:
                sample = try_recv()
            except zenoh.ZError:  # undeclared, or the session closed
                return None
            if sample is None:
                return None
            msg = self._decode(sample)
            if msg is not None:
                self.last, self.last_rx_s = msg, time.monotonic()
                return msg

    def latest(self) -> T | None:
        """Latest-value form: the newest valid message since the last call, or None."""
        with self._slot_lock:
            newest, self._new = self._new, None
        return newest

    def get(self, timeout_s: float | None = None) -> T | None:
        """Queue form: the next valid message, or None after `timeout_s`."""
        if self._queue is None:
            raise TypeError("get() needs a Subscriber created with queue_size > 0")
        try:
            return self._queue.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def drain(self) -> None:
        """Queue form: drop everything queued."""
        if self._queue is not None:
            while True:
                try:
                    self._queue.get_nowait()
                except queue.Empty:
                    return

    def age_s(self) -> float | None:
        """Seconds since the newest valid message arrived (None: never)."""
        return None if self.last_rx_s is None else time.monotonic() - self.last_rx_s

    def undeclare(self) -> None:
        with contextlib.suppress(zenoh.ZError):
            self._sub.undeclare()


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


# ------------------------------------------------------------------------------------- Bus


class Bus:
    """A session with the run's keys and counters: the one object a process uses for the bus.

    `with open_bus(cfg) as bus:` closes the session (and every declaration) on exit.
    """

    def __init__(self, cfg: BusConfig, session: zenoh.Session | None = None) -> None:
        self.cfg = cfg
        self.keys = keys(cfg.run)
        self.stats = BusStats()
        self.session = session if session is not None else open_session(cfg)
        self._tokens: list[zenoh.LivelinessToken] = []

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if not self.session.is_closed():
            self.session.close()

    def publisher(
        self,
        key: str,
        kind: type[T],
        *,
        reliable: bool = False,
        observers_only: bool = False,
        remote_only: bool = False,
    ) -> Publisher[T]:
        """`observers_only`: skip the put while no subscriber matches (see Publisher);
        `remote_only`: to other sessions only (this session's own subscribers never see it)."""
        return Publisher(
            self.session,
            key,
            kind,
            self.stats,
            reliable=reliable,
            observers_only=observers_only,
            remote_only=remote_only,
        )

    def subscriber(
        self,
        key: str,
        kind: type[T],
        *,
        callback: Callable[[T, str], None] | None = None,
        queue_size: int = 0,
        ring: int | None = None,
        fifo: int = 0,
        remote_only: bool = False,
    ) -> Subscriber[T]:
        return Subscriber(
            self.session,
            key,
            kind,
            self.stats,
            callback=callback,
            queue_size=queue_size,
            ring=ring,
            fifo=fifo,
            remote_only=remote_only,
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


def config_from_args(
    run: str = "default",
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    lease_ms: int | None = None,
    mode: str | None = None,
    config_file: str | None = None,
) -> BusConfig:
    """BusConfig from command-line options (shared by `cosim run`, `cosim lever`, `cosim web`)."""
    return BusConfig(
        run=run,
        mode=mode,  # type: ignore[arg-type]
        listen=tuple(listen or ()),
        connect=tuple(connect or ()),
        lease_ms=lease_ms,
        config_file=config_file,
    )


def add_bus_arguments(
    p: Any, *, listen_default: list[str] | None, connect_default: list[str] | None
) -> None:
    """Add --run, --listen, --connect, --lease, --zenoh-mode, --config to an argparse parser."""
    p.add_argument("--run", default="default", help="run id: keys live under flightdeck/<run>/")
    p.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        default=None,
        help=f"Zenoh endpoint to listen on (repeatable; default {listen_default or 'loopback, any port'})",
    )
    p.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        default=None,
        help=f"Zenoh endpoint to connect to (repeatable; default {connect_default or 'none'})",
    )
    p.add_argument(
        "--lease",
        type=int,
        default=None,
        metavar="MS",
        help=f"link lease in ms (default {DEFAULT_LEASE_MS})",
    )
    p.add_argument(
        "--zenoh-mode", choices=MODES, default=None, help="Zenoh session mode (default peer)"
    )
    p.add_argument(
        "--config",
        default=None,
        metavar="FILE",
        help="a Zenoh JSON5 config file (replaces the loopback defaults)",
    )
    p.set_defaults(_bus_listen_default=listen_default, _bus_connect_default=connect_default)


def config_from_namespace(args: Any) -> BusConfig:
    """BusConfig from the options add_bus_arguments added (defaults apply without a config file)."""
    listen = args.listen
    connect = args.connect
    if args.config is None:
        if listen is None:
            listen = getattr(args, "_bus_listen_default", None)
        if connect is None:
            connect = getattr(args, "_bus_connect_default", None)
    return config_from_args(args.run, listen, connect, args.lease, args.zenoh_mode, args.config)


def main(argv: list[str] | None = None) -> int:
    """`python -m cosim.bus`: a bare Zenoh router (a session in router mode) until Ctrl-C."""
    import argparse
    import signal
    import sys

    ap = argparse.ArgumentParser(prog="python -m cosim.bus", description=main.__doc__)
    add_bus_arguments(ap, listen_default=[DEFAULT_ENDPOINT], connect_default=None)
    ap.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    args = ap.parse_args(argv)
    if args.zenoh_mode is None:
        args.zenoh_mode = "router"
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        cfg = config_from_namespace(args)
        with open_bus(cfg):
            print(f"cosim router: {cfg.listen} (mode {cfg.mode})", file=sys.stderr, flush=True)
            stop.wait(args.duration)
    except UserError as exc:
        print(f"cosim router: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
