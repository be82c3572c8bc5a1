"""Recordings: every bus message and model state of a run, in MCAP (Foxglove opens it).

One MCAP channel a key (topic = the bus key, e.g. `flightdeck/default/host/powertrain`), JSON
messages with a JSON Schema per message type (generated from cosim/contracts/messages.py), log time =
simulation time in ns. A writer process (cosim/host/recording_writer.py) writes the file in
small chunks and flushes it as it goes, off the host loop; `close()` (called on normal end,
Ctrl-C and SIGTERM) hands it the last messages and it writes the index and the footer. The
host killed (kill -9), the writer still ends the file with what it was handed (all but the
last `flush_every_s`). A file cut short (the writer killed too) still reads up to its last
whole chunk, and one with a broken chunk reads past it: `read_recording` says how much it
recovered (cosim.host.mcap_scan).

`read_recording(path)` yields `(key, t_s, msg)` with `msg` decoded back to its message type.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec

from cosim.contracts.errors import UserError
from cosim.contracts.keys import type_of
from cosim.contracts.recording import MAGIC, TYPES
from cosim.host.mcap_scan import McapScan
from cosim.host.recording_writer import FRAME


def scene_content(scene: Any) -> tuple:
    """What a scene (a HapticScene) renders and says, without its seq and time: the lever in
    real time stamps every scene it sends anew, so the recording compares this (in every
    mode: cosim.host.mission)."""
    return (scene.friction, scene.bumps, scene.graininess, scene.return_force, scene.cues)


class Recorder:
    """Writes (key, t_s, msg) to an MCAP file; one channel per key, one schema per type.

    The host loop only encodes each message (msgspec JSON, in C) and appends it to a batch;
    a writer process (cosim/host/recording_writer.py) builds the MCAP records, compresses the
    chunks (zstd) and writes the file. The batch goes to it through a pipe when it holds
    `batch_size` messages or `flush_every_s` of wall time has passed (`maybe_flush`), so a
    killed host loses at most that; the writer ends the file (last chunk, index, footer)
    when the pipe closes, whether the host called `close()` or died. Measured here: the MCAP
    record building and zstd were 86 % of the recording's cost in the host loop (issue 20).

    Ctrl-C and SIGTERM wait for a hand-over in progress: a Python signal handler runs between
    any two bytecodes of the main thread, and a KeyboardInterrupt raised in the middle of a
    write would leave half a frame in the pipe (before the writer process, inside the MCAP
    writer, a chunk whose index counted a message its data did not hold). While it records,
    the Recorder stands in front of the SIGINT and SIGTERM handlers (main thread only): a
    signal during a write is held and handed to the handler that was there before as soon as
    the write is done.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        metadata: dict[str, str] | None = None,
        chunk_size: int = 256 * 1024,
        flush_every_s: float = 0.5,
        batch_size: int = 2048,
    ) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        except OSError as exc:
            raise UserError(f"recording {self.path}: cannot write: {exc}") from None
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "cosim.host.recording_writer", str(fd)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                pass_fds=(fd,),
                start_new_session=True,  # a terminal's Ctrl-C goes to the host, not here
            )
        except OSError as exc:
            raise UserError(f"recording {self.path}: cannot start its writer: {exc}") from None
        finally:
            os.close(fd)
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._pipe = self._proc.stdin
        with contextlib.suppress(OSError, AttributeError):  # Linux: room for a whole batch
            fcntl.fcntl(self._pipe.fileno(), fcntl.F_SETPIPE_SZ, 1 << 20)
        if self._proc.stdout.read(1) != b"r":
            self._pipe.close()
            self._proc.stdout.close()
            self._proc.wait()
            raise UserError(f"recording {self.path}: the writer process did not start")
        self._schema_json: dict[type, bytes] = {}
        self._index: dict[str, int] = {}
        self._batch: list[tuple[int, int, bytes]] = []
        self._batch_size = batch_size
        self._enc = msgspec.json.Encoder()
        self._flush_every_s = flush_every_s
        self._next_flush = time.monotonic() + flush_every_s
        self.closed = False
        self.refused = 0
        """Messages on keys outside the key table (never given a channel)."""
        self._writing = False
        self._held: tuple[int, Any] | None = None
        self._handlers: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                self._handlers[sig] = signal.signal(sig, self._on_signal)
        meta = {k: str(v) for k, v in metadata.items()} if metadata else {}
        self._send(("start", chunk_size, meta))

    # -- signals: never in the middle of a write -------------------------------------------

    def _on_signal(self, signum: int, frame: Any) -> None:
        if self._writing:
            self._held = (signum, frame)
            return
        self._deliver(signum, frame)

    def _deliver(self, signum: int, frame: Any) -> None:
        """What the handler in place before this Recorder would have done."""
        prev = self._handlers.get(signum, signal.SIG_DFL)
        if callable(prev):
            prev(signum, frame)
        elif prev == signal.SIG_DFL:
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)

    def _done_writing(self) -> None:
        self._writing = False
        if self._held is not None:
            held, self._held = self._held, None
            self._deliver(*held)

    def _restore_handlers(self) -> None:
        for sig, prev in self._handlers.items():
            try:
                if signal.getsignal(sig) == self._on_signal:
                    signal.signal(sig, prev if prev is not None else signal.SIG_DFL)
            except (ValueError, TypeError):  # pragma: no cover - not the main thread any more
                pass

    # -- the hand-over to the writer process -------------------------------------------------

    def _send(self, frame: tuple) -> None:
        """One frame down the pipe, whole (call with signals held)."""
        body = pickle.dumps(frame, protocol=pickle.HIGHEST_PROTOCOL)
        try:
            self._pipe.write(FRAME.pack(len(body)))
            self._pipe.write(body)
        except (BrokenPipeError, OSError) as exc:
            raise UserError(  # an I/O failure (its disk full): exit code 1
                f"recording {self.path}: the writer process is gone: {exc}", 1
            ) from None

    def _send_batch(self) -> None:
        """The batch to the writer, signals held (a list append needs no such care)."""
        self._writing = True
        try:
            batch, self._batch = self._batch, []
            self._send(("batch", batch))
            self._pipe.flush()
        finally:
            self._done_writing()

    def _channel(self, key: str, kind: type) -> int:
        schema = self._schema_json.get(kind)
        if schema is None:
            schema = self._schema_json[kind] = json.dumps(msgspec.json.schema(kind)).encode()
        self._writing = True
        try:
            index = len(self._index)
            self._send(("channel", index, key, kind.__name__, schema))
            self._index[key] = index
        finally:
            self._done_writing()
        return index

    def write(self, key: str, t_s: float, msg: msgspec.Struct) -> None:
        """Record `msg` on `key`'s channel; a key outside the key table (or of another type)
        gets no channel: counted in `refused`, not written (issue 15)."""
        data = self._enc.encode(msg)
        index = self._index.get(key)
        if index is None:
            if type_of(key) is not type(msg):
                self.refused += 1
                return
            index = self._channel(key, type(msg))
        batch = self._batch
        batch.append((index, int(t_s * 1e9), data))
        if len(batch) >= self._batch_size:
            self._send_batch()

    def maybe_flush(self) -> None:
        """Hand the batch over if `flush_every_s` of wall time has passed (call it now and then)."""
        now = time.monotonic()
        if now >= self._next_flush:
            self._next_flush = now + self._flush_every_s
            if self._batch:
                self._send_batch()

    def close(self, timeout_s: float = 60.0) -> None:
        """The last batch, then the writer ends the file (a signal meanwhile waits for it)."""
        if self.closed:
            return
        self.closed = True
        self._writing = True  # a signal now waits for the footer
        try:
            try:
                if self._batch:  # (signals are held already: not _send_batch)
                    batch, self._batch = self._batch, []
                    self._send(("batch", batch))
            finally:
                with contextlib.suppress(OSError):
                    self._pipe.close()
                try:
                    code = self._proc.wait(timeout_s)
                except subprocess.TimeoutExpired:
                    self._proc.kill()
                    self._proc.wait()
                    code = -9
                if self._proc.stdout is not None:
                    self._proc.stdout.close()
            if code != 0:
                raise UserError(  # an I/O failure (a full disk): exit code 1
                    f"recording {self.path}: the writer process failed (exit {code})", 1
                )
        finally:
            self._restore_handlers()
            self._done_writing()  # a signal held meanwhile goes to the handler before ours

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RecordingReader:
    """Iterates `(key, t_s, msg)` in file order over the readable part of a recording; after
    the iteration, `damaged` (something was skipped, or the file ends early), `recovered` (the
    messages read) and `lost` (those the file's statistics count beyond them; None: unknown)
    say what happened (cosim.host.mcap_scan). `note()` is the one-line warning of a damaged
    file. A missing or non-MCAP file is a UserError at the first `next`."""

    def __init__(self, path: str | Path, decode: bool = True) -> None:
        self.path = Path(path)
        self.decode = decode
        self._scan: McapScan | None = None
        self._it = self._read()

    def __iter__(self) -> RecordingReader:
        return self

    def __next__(self) -> tuple[str, float, Any]:
        return next(self._it)

    @property
    def damaged(self) -> bool:
        return self._scan is not None and self._scan.damaged

    @property
    def recovered(self) -> int:
        return 0 if self._scan is None else self._scan.messages

    @property
    def lost(self) -> int | None:
        return None if self._scan is None else self._scan.lost

    def note(self) -> str:
        """ "" for a whole file, else what was recovered of a damaged one."""
        sc = self._scan
        if sc is None or not sc.damaged:
            return ""
        what = []
        if sc.skipped_chunks or sc.resyncs:
            what.append(f"{sc.skipped_chunks + sc.resyncs} damaged part(s) skipped")
        if sc.truncated or not sc.ended:
            what.append("cut short")
        lost = f", {sc.lost} lost" if sc.lost else ""
        return (
            f"recording {self.path} is damaged ({', '.join(what) or 'incomplete'}): "
            f"{sc.messages} messages recovered{lost}"
        )

    def _read(self) -> Iterator[tuple[str, float, Any]]:
        p = self.path
        try:
            f = open(p, "rb")  # noqa: SIM115 - closed below
        except OSError as exc:
            raise UserError(f"recording {p}: cannot read: {exc}") from None
        with f:
            if f.read(len(MAGIC)) != MAGIC:
                raise UserError(f"recording {p}: not an MCAP file")
            f.seek(0)
            scan = self._scan = McapScan(f)
            decoders: dict[int, Any] = {}
            for schema, channel, message in scan:
                t_s = message.log_time / 1e9
                try:
                    if not self.decode:
                        yield channel.topic, t_s, json.loads(message.data)
                        continue
                    dec = decoders.get(channel.id)
                    if dec is None:
                        kind = TYPES.get(schema.name) if schema is not None else None
                        dec = decoders[channel.id] = (
                            msgspec.json.Decoder(kind)
                            if kind is not None
                            else msgspec.json.Decoder()
                        )
                    msg = dec.decode(message.data)
                except (ValueError, msgspec.DecodeError):
                    scan.messages -= 1
                    scan.truncated = True  # a message that does not decode: damage
                    continue
                yield channel.topic, t_s, msg


def read_recording(path: str | Path, decode: bool = True) -> RecordingReader:
    """(key, t_s, msg) in file order, past damage (a `RecordingReader`: after the iteration its
    `damaged`, `recovered`, `lost` and `note()` say what was read).

    With `decode=False` msg is the JSON object as a dict (for types this build does not know).
    """
    return RecordingReader(path, decode)
