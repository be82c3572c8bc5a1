"""The Zenoh edge: the only package that imports Zenoh.

`config` (BusConfig, sessions, command-line options), `stats` (counters by key), `pubsub`
(typed publishers and the four readers), `liveliness` (who is on the bus), `session` (`Bus`, the one
object a process uses), `pacing` (a loop paced on the wall clock, real-time priority), `router`
(`python -m cosim.bus`). The keys and message types come from `cosim.contracts`.

Defaults keep everything on loopback: peer mode, explicit `tcp/127.0.0.1` endpoints,
multicast scouting off, a 500 ms link lease so that a hung peer is noticed within a second.
Sessions are always closed: use `with open_bus(cfg) as bus:`.
"""

from cosim.bus.config import (
    CONFIG_ENV,
    DEFAULT_ENDPOINT,
    DEFAULT_KEEP_ALIVE,
    DEFAULT_LEASE_MS,
    DEFAULT_PORT,
    LOOPBACK_ANY_PORT,
    MODES,
    BusConfig,
    Mode,
    add_bus_arguments,
    config_from_args,
    config_from_namespace,
    open_session,
)
from cosim.bus.liveliness import LivelinessWatch
from cosim.bus.pubsub import (
    READ_MAX,
    CallbackReader,
    LatestReader,
    LatestValue,
    PollReader,
    Publisher,
    QueueReader,
)
from cosim.bus.session import Bus, open_bus
from cosim.bus.stats import BusStats, KeyStats
from cosim.contracts.keys import Keys, keys

__all__ = [
    "CONFIG_ENV",
    "DEFAULT_ENDPOINT",
    "DEFAULT_KEEP_ALIVE",
    "DEFAULT_LEASE_MS",
    "DEFAULT_PORT",
    "LOOPBACK_ANY_PORT",
    "MODES",
    "READ_MAX",
    "Bus",
    "BusConfig",
    "BusStats",
    "CallbackReader",
    "KeyStats",
    "Keys",
    "LatestReader",
    "LatestValue",
    "LivelinessWatch",
    "Mode",
    "PollReader",
    "Publisher",
    "QueueReader",
    "add_bus_arguments",
    "config_from_args",
    "config_from_namespace",
    "keys",
    "open_bus",
    "open_session",
]
