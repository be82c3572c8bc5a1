"""`--cluster` and `--shard`: which executor runs a batch, and which part of it this machine takes.

`--cluster` forms (all need the optional extra `flightdeck-cosim[cluster]`):

- `local:N`: a Dask LocalCluster of N worker processes on this machine, one thread each,
  scheduler and dashboard on 127.0.0.1.
- `tcp://HOST:PORT`: an existing Dask scheduler (`dask scheduler` + `dask worker` on a lab's
  machines, each with the same flightdeck-cosim installed).
- `slurm`, `pbs`, `sge`: a dask-jobqueue cluster; `--cluster-config FILE` (TOML) gives the job
  template: top-level `jobs` (how many batch jobs to submit), optional `batch` (items per task),
  and a `[job]` table passed to dask-jobqueue (`cores`, `memory`, `walltime`, `queue`,
  `account`, `python`, `job_script_prologue`, ...; any key dask-jobqueue does not know is refused).

Every worker must run the same code as the caller: its `code_version()` (package version and a
SHA-256 of the source) is compared at start, and a worker that differs is refused by name.
"""

from __future__ import annotations

import inspect
import logging
import os
import re
import socket
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.contracts.errors import UserError
from cosim.experiments.provenance import code_version
from cosim.scaleout.executor import DaskExecutor, Executor, PoolExecutor

JOBQUEUE_KINDS = {"slurm": "SLURMCluster", "pbs": "PBSCluster", "sge": "SGECluster"}
CONNECT_TIMEOUT_S = 10.0
"""How long to wait for an existing scheduler to answer before giving up (exit 2)."""
CONFIG_MAX_BYTES = 1 << 20


def version_tag() -> str:
    """The code version as one string: `<package version>+<first 16 hex of the source hash>`."""
    v = code_version()
    return f"{v['package_version']}+{v['source_sha256'][:16]}"


def worker_identity() -> dict[str, str]:
    """What a worker records in each row it makes: its host and its code version."""
    return {"worker_host": socket.gethostname(), "code_version": version_tag()}


@dataclass(frozen=True)
class Shard:
    """`--shard I/N`: this machine takes the items whose position k has k % N == I - 1."""

    index: int
    count: int

    def take(self, items: list[Any]) -> list[Any]:
        return [x for k, x in enumerate(items) if k % self.count == self.index - 1]

    def __str__(self) -> str:
        return f"{self.index}/{self.count}"


def parse_shard(text: str | None) -> Shard | None:
    if text is None:
        return None
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text)
    if not m:
        raise UserError(f"--shard {text!r}: give I/N, e.g. 1/2 (this machine's part of N)")
    i, n = int(m.group(1)), int(m.group(2))
    if n < 1 or not 1 <= i <= n:
        raise UserError(f"--shard {text}: I must be 1..N and N >= 1 (here I={i}, N={n})")
    return Shard(i, n)


def _import_distributed() -> Any:
    try:
        import distributed  # the optional extra: imported only when a cluster is asked for
    except ImportError:
        raise UserError(
            "--cluster needs Dask: pip install 'flightdeck-cosim[cluster]' "
            "(dask distributed and dask-jobqueue)"
        ) from None
    return distributed


def _read_config(path: str | None, kind: str) -> dict[str, Any]:
    if path is None:
        raise UserError(f"--cluster {kind}: give the job template with --cluster-config FILE")
    p = Path(path)
    try:
        if not p.is_file():
            raise UserError(f"--cluster-config {path}: not a regular file")
        if p.stat().st_size > CONFIG_MAX_BYTES:
            raise UserError(f"--cluster-config {path}: larger than {CONFIG_MAX_BYTES} bytes")
        data = tomllib.loads(p.read_text("utf-8"))
    except OSError as exc:
        raise UserError(f"--cluster-config {path}: cannot read: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"--cluster-config {path}: not valid TOML: {exc}") from None
    unknown = sorted(set(data) - {"jobs", "batch", "job"})
    if unknown:
        raise UserError(
            f"--cluster-config {path}: unknown key {unknown[0]!r} (known: jobs, batch, [job])"
        )
    for key in ("jobs", "batch"):
        v = data.get(key, 1)
        if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= 10_000:
            raise UserError(f"--cluster-config {path}: {key} = {v!r}: an integer 1..10000")
    if not isinstance(data.get("job", {}), Mapping):
        raise UserError(f"--cluster-config {path}: [job] must be a table")
    return data


def _jobqueue_keys(cls: Any) -> set[str]:
    """Every keyword the cluster class, its job class and the base job accept."""
    from dask_jobqueue.core import Job  # the optional extra

    keys: set[str] = set()
    for f in (cls.__init__, cls.job_cls.__init__, Job.__init__):
        keys |= {
            n
            for n, p in inspect.signature(f).parameters.items()
            if n != "self" and p.kind is not inspect.Parameter.VAR_KEYWORD
        }
    return keys


def jobqueue_cluster(kind: str, config_path: str | None) -> tuple[Any, dict[str, Any]]:
    """A dask-jobqueue cluster built from the TOML template (not yet scaled), and the config."""
    _import_distributed()
    try:
        import dask_jobqueue
    except ImportError:
        raise UserError(
            f"--cluster {kind} needs dask-jobqueue: pip install 'flightdeck-cosim[cluster]'"
        ) from None
    data = _read_config(config_path, kind)
    cls = getattr(dask_jobqueue, JOBQUEUE_KINDS[kind])
    job = dict(data.get("job", {}))
    known = _jobqueue_keys(cls)
    for key in job:
        if key not in known:
            raise UserError(
                f"--cluster-config {config_path}: [job] {key!r} is not a {cls.__name__} setting"
            )
    job.setdefault("cores", 1)
    job.setdefault("memory", "4GB")
    job.setdefault("processes", job["cores"])
    try:
        cluster = cls(**job)
    except (TypeError, ValueError) as exc:
        raise UserError(f"--cluster-config {config_path}: [job]: {exc}") from None
    return cluster, data


def check_workers(client: Any) -> None:
    """Refuse (exit 2) when a connected worker runs other code than this process."""
    mine = version_tag()
    theirs = client.run(version_tag)
    for addr, tag in sorted(theirs.items()):
        if tag != mine:
            raise UserError(
                f"Dask worker {addr} runs flightdeck-cosim {tag}, this process {mine}: "
                "install the same version on every worker (docs/experiments.md, on a cluster)"
            )


def _probe(spec: str) -> None:
    """Fail at once, not after the connect timeout, when nothing listens at a tcp:// address."""
    m = re.fullmatch(r"tcp://\[?([^\]]+?)\]?:(\d+)", spec)
    if not m:
        if spec.startswith("tcp://"):
            raise UserError(f"--cluster {spec}: give tcp://HOST:PORT")
        return
    host, port = m.group(1), int(m.group(2))
    if not 0 < port < 65536:
        raise UserError(f"--cluster {spec}: port {port} is not 1..65535")
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        raise UserError(
            f"--cluster {spec}: no Dask scheduler there ({exc.strerror or type(exc).__name__})"
        ) from None


def make_executor(
    cluster: str | None, jobs: int | None = None, config: str | None = None, batch: int = 1
) -> Executor:
    """The executor for `--cluster` (None: the local process pool of `jobs` processes)."""
    if cluster is None:
        return PoolExecutor(max(1, int(jobs or os.cpu_count() or 1)))
    spec = cluster.strip()
    m = re.fullmatch(r"local:(\d+)", spec)
    if m:
        n = int(m.group(1))
        if not 1 <= n <= 512:
            raise UserError(f"--cluster {spec}: N must be 1..512")
        distributed = _import_distributed()
        lc = distributed.LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            silence_logs=logging.ERROR,  # Dask's own chatter stays off the progress line
        )
        client = distributed.Client(lc)
        return DaskExecutor(client, lc, label=f"dask local:{n}", batch=batch)
    if spec.startswith("tcp://") or spec.startswith("tls://"):
        distributed = _import_distributed()
        _probe(spec)
        try:
            client = distributed.Client(spec, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            raise UserError(
                f"--cluster {spec}: no Dask scheduler answered within "
                f"{CONNECT_TIMEOUT_S:.0f} s ({type(exc).__name__})"
            ) from None
        try:
            check_workers(client)
        except BaseException:
            client.close()
            raise
        return DaskExecutor(client, None, label=f"dask {spec}", batch=batch)
    if spec in JOBQUEUE_KINDS:
        jq, data = jobqueue_cluster(spec, config)
        jq.scale(jobs=int(data.get("jobs", 1)))
        distributed = _import_distributed()
        client = distributed.Client(jq)
        return DaskExecutor(
            client,
            jq,
            label=f"dask {spec} ({data.get('jobs', 1)} jobs)",
            batch=data.get("batch", 1),
        )
    raise UserError(
        f"--cluster {spec!r}: give local:N, tcp://HOST:PORT or one of "
        f"{', '.join(sorted(JOBQUEUE_KINDS))} (with --cluster-config FILE)"
    )
