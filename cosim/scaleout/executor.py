"""One interface for every batch of independent runs: a local process pool or a Dask cluster.

An executor maps a picklable, module-level function over a list of picklable items and yields
each result as soon as it is finished, in any order. Experiment trials, the `cosim paper` grid
and benchmark repeats use it; they keep the bookkeeping (what is done, where it is written) on
the calling side, so a result is written once, by the caller, whatever the executor did.

- `SerialExecutor`: in this process, one item after the other.
- `PoolExecutor`: spawned worker processes (a fresh interpreter each: JSBSim and the JIT start
  clean), `multiprocessing`'s `imap_unordered`; Ctrl-C terminates the workers at once.
- `DaskExecutor`: `dask.distributed` futures (a LocalCluster, an existing scheduler or a
  dask-jobqueue cluster, see `cosim.scaleout.cluster`). A worker that dies loses only the item it
  was running: the scheduler runs it again elsewhere (Dask's `allowed-failures`, 3 by default);
  an item that kills workers more often than that comes back through `on_error`. Items are sent
  in batches of `batch` (scheduling overhead per task is ~1 ms; a batch is rerun whole if its
  worker dies), and each result is yielded as its batch completes.
"""

from __future__ import annotations

import multiprocessing as mp
import uuid
from collections.abc import Callable, Generator, Sequence
from typing import Any, Protocol, TypeVar

T = TypeVar("T")
R = TypeVar("R")

ErrorFn = Callable[[Any, BaseException], Any]
"""What an item whose run failed in the executor itself (not in `fn`) becomes: (item, exc) -> result."""


class Executor(Protocol):
    """Maps `fn` over `items`, yielding results as they finish (any order)."""

    label: str
    """What runs the items, for a progress line: "2 local processes", "dask tcp://...". """
    dashboard: str | None
    """The Dask dashboard's address, when there is one."""

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Sequence[Any], on_error: ErrorFn | None = None
    ) -> Generator[Any, None, None]: ...

    def close(self) -> None: ...


class SerialExecutor:
    """Every item in this process, in order."""

    label = "this process"
    dashboard: str | None = None

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Sequence[Any], on_error: ErrorFn | None = None
    ) -> Generator[Any, None, None]:
        for item in items:
            yield fn(item)

    def close(self) -> None:
        pass


class PoolExecutor:
    """`processes` spawned worker processes (today's runner, unchanged)."""

    dashboard: str | None = None

    def __init__(self, processes: int) -> None:
        self.processes = max(1, int(processes))
        self.label = f"{self.processes} local process{'es' if self.processes > 1 else ''}"

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Sequence[Any], on_error: ErrorFn | None = None
    ) -> Generator[Any, None, None]:
        if self.processes == 1 or len(items) <= 1:
            yield from SerialExecutor().map_unordered(fn, items)
            return
        pool = mp.get_context("spawn").Pool(min(self.processes, len(items)))
        try:
            yield from pool.imap_unordered(fn, items)
        except BaseException:
            pool.terminate()
            pool.join()
            raise
        pool.close()
        pool.join()

    def close(self) -> None:
        pass


def _run_batch(fn: Callable[[Any], Any], batch: Sequence[Any]) -> list[Any]:
    return [fn(item) for item in batch]


class DaskExecutor:
    """Futures on a `distributed.Client`; owns (and closes) the cluster when given one."""

    def __init__(self, client: Any, cluster: Any = None, label: str = "", batch: int = 1) -> None:
        self.client = client
        self.cluster = cluster
        self.batch = max(1, int(batch))
        self.label = label or f"dask {client.scheduler.address}"
        try:
            self.dashboard = client.dashboard_link or None
        except Exception:  # no dashboard (bokeh missing): the address is simply not shown
            self.dashboard = None

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Sequence[Any], on_error: ErrorFn | None = None
    ) -> Generator[Any, None, None]:
        from distributed import as_completed  # the optional extra, imported only when used

        batches = [list(items[i : i + self.batch]) for i in range(0, len(items), self.batch)]
        tag = uuid.uuid4().hex[:8]
        futures = {
            self.client.submit(_run_batch, fn, b, pure=False, key=f"cosim-batch-{tag}-{i}"): b
            for i, b in enumerate(batches)
        }
        try:
            for fut in as_completed(list(futures)):
                batch = futures[fut]
                try:
                    results = fut.result()
                except Exception as exc:
                    if on_error is None:
                        raise
                    results = [on_error(item, exc) for item in batch]
                yield from results
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise

    def futures(self) -> Any:
        """The cluster as a `concurrent.futures.Executor` (for code that takes one)."""
        return self.client.get_executor(pure=False)

    def close(self) -> None:
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()
