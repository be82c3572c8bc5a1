"""`python -m cosim.bus`: a bare Zenoh router."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from cosim.bus.config import DEFAULT_ENDPOINT, add_bus_arguments, config_from_namespace
from cosim.bus.session import open_bus
from cosim.contracts.errors import UserError

log = logging.getLogger("cosim.bus")


def main(argv: list[str] | None = None) -> int:
    """`python -m cosim.bus`: a bare Zenoh router (a session in router mode) until Ctrl-C."""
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
