"""Bus configuration: BusConfig (loopback defaults, a Zenoh JSON5 file), sessions, command-line options."""

from __future__ import annotations

import json
import logging
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import zenoh

from cosim.contracts.errors import UserError, require
from cosim.contracts.keys import RUN_RE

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
        require(bool(RUN_RE.match(self.run)), "run", self.run, "1-64 of [A-Za-z0-9_-]")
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
