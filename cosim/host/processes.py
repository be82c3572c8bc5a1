"""The processes a host starts (`cosim lever`, `cosim web`) and the loopback ports it picks."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

from cosim.contracts.errors import UserError


@dataclass
class BusOptions:
    """The host's bus configuration beyond its endpoint (run_mission's arguments)."""

    listen: str | None = None
    connect: tuple[str, ...] = ()
    lease_ms: int | None = None
    config_file: str | None = None
    foxglove_port: int | None = None
    """`cosim foxglove` beside the run on this port (`cosim run --foxglove`), or none."""


def spawn(
    cmd: list[str], what: str, quiet: bool = True, keep_stdout: bool = False
) -> subprocess.Popen:
    """`cosim <cmd>` with this interpreter, in a process group of its own (so that it and
    anything it starts are killed together, `stop`); quiet: stderr to a temporary file (never a
    pipe nobody reads, which would block a chatty child once it fills) and stdout dropped, or
    kept in a temporary file with `keep_stdout` (`last_json`)."""
    argv = [sys.executable, "-m", "cosim", *cmd]
    out_file = tempfile.TemporaryFile() if keep_stdout else None  # noqa: SIM115 - closed in stop
    out = out_file if keep_stdout else (subprocess.DEVNULL if quiet else None)
    err = tempfile.TemporaryFile() if quiet else None  # noqa: SIM115 - closed in stop
    try:
        proc = subprocess.Popen(argv, stdout=out, stderr=err, start_new_session=True)
    except OSError as exc:
        raise UserError(f"cannot start {what}: {exc}") from None
    proc.err_file = err  # type: ignore[attr-defined]
    proc.out_file = out_file  # type: ignore[attr-defined]
    return proc


def last_json(proc: subprocess.Popen) -> dict | None:
    """The last line of a stopped child's kept stdout as a JSON object (`cosim lever --json`:
    its statistics), or None."""
    f = getattr(proc, "out_file", None)
    if f is None or f.closed:
        return None
    f.seek(0)
    lines = f.read().decode(errors="replace").strip().splitlines()
    try:
        out = json.loads(lines[-1]) if lines else None
    except ValueError:
        return None
    return out if isinstance(out, dict) else None


def last_error_line(proc: subprocess.Popen) -> str:
    f = getattr(proc, "err_file", None)
    if f is None:
        return ""
    f.seek(0)
    lines = f.read().decode(errors="replace").strip().splitlines()
    return lines[-1] if lines else ""


def stop(proc: subprocess.Popen | None, timeout_s: float = 3.0) -> None:
    """Stop a child we started: SIGINT (it closes its bus session), then SIGKILL to its group."""
    if proc is not None:
        stop_all([proc], timeout_s)


def stop_all(procs: list[subprocess.Popen], timeout_s: float = 2.0) -> None:
    """Stop the children together within about `timeout_s`: SIGINT to each, then SIGKILL to
    the process group of any still running; every child is reaped. Their kept output files
    stay readable (`last_json`) until `release`."""
    for p in procs:
        if p.poll() is None:
            with contextlib.suppress(OSError):
                p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + timeout_s
    for p in procs:
        try:
            p.wait(max(deadline - time.monotonic(), 0.01))
        except subprocess.TimeoutExpired:
            kill_group(p)
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(1.0)
        with contextlib.suppress(OSError):
            os.killpg(p.pid, signal.SIGKILL)  # anything the child left in its group
        f = getattr(p, "err_file", None)
        if f is not None:
            f.close()


def kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL the child's process group (its own session: `spawn`)."""
    with contextlib.suppress(OSError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(OSError):
        proc.kill()


def release(procs: list[subprocess.Popen]) -> None:
    """Close the kept stdout files of stopped children."""
    for p in procs:
        f = getattr(p, "out_file", None)
        if f is not None:
            f.close()


def take(procs: list[subprocess.Popen], pid: int | None) -> subprocess.Popen | None:
    """Remove the child `pid` from `procs` (so that it is not stopped with them) and return it."""
    for p in procs:
        if p.pid == pid:
            procs.remove(p)
            return p
    return None


def port_free(port: int, host: str = "127.0.0.1") -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        # as a listening server does: a connection of a previous run in TIME_WAIT does not
        # make the port busy, a listener does
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
