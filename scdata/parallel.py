"""One executor API over local processes (joblib) and Dask distributed.

Long jobs (render, score, bench) hand independent tasks to :func:`parallel_map`; which engine
runs them is an :class:`ExecutorSpec`: ``jobs`` local worker processes (joblib / loky), an
existing Dask cluster (``scheduler="tcp://host:port"``) or a new ``distributed.LocalCluster`` on
loopback (``local_cluster=N``). Tasks must be pure functions of their arguments (each writes
its own output atomically), so results are identical whatever runs them, and a task lost with
a killed worker can simply run again (Dask does so by itself).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class ExecutorSpec:
    """Where tasks run: ``jobs`` local processes, or a Dask cluster (``scheduler`` address, or
    ``local_cluster`` = number of workers of a LocalCluster started for this run)."""

    jobs: int = 1
    scheduler: str | None = None
    local_cluster: int | None = None

    def __post_init__(self) -> None:
        if self.jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {self.jobs}")
        if self.scheduler and self.local_cluster:
            raise ValueError("give either a scheduler address or local_cluster, not both")
        if self.local_cluster is not None and self.local_cluster < 1:
            raise ValueError(f"local_cluster must be >= 1, got {self.local_cluster}")

    @property
    def uses_dask(self) -> bool:
        return bool(self.scheduler or self.local_cluster)

    def describe(self) -> str:
        if self.scheduler:
            return f"dask scheduler {self.scheduler}"
        if self.local_cluster:
            return f"dask LocalCluster ({self.local_cluster} workers on loopback)"
        return f"{self.jobs} local process(es)"


@contextlib.contextmanager
def dask_client(spec: ExecutorSpec) -> Iterator[Any]:
    """A ``distributed.Client`` for ``spec`` (starting and closing a LocalCluster if asked)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise RuntimeError("Dask is not installed: pip install 'scdata[distributed]'") from None
    if spec.scheduler:
        client = Client(spec.scheduler, timeout=30)
        try:
            yield client
        finally:
            client.close()
        return
    cluster = LocalCluster(
        n_workers=spec.local_cluster or 1,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    )
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def parallel_map(
    fn: Callable[[T], R], items: Iterable[T], spec: ExecutorSpec | None = None, retries: int = 2
) -> Iterator[R]:
    """Apply ``fn`` to every item; yield results as they complete (order not guaranteed).

    ``retries``: Dask re-runs a task lost with its worker this many times (joblib restarts its
    pool on a worker crash and raises; the caller's resumable job then skips finished work).
    """
    s = spec or ExecutorSpec()
    todo = list(items)
    if not s.uses_dask and s.jobs == 1:
        for it in todo:
            yield fn(it)
        return
    if not s.uses_dask:
        from joblib import Parallel, delayed

        yield from Parallel(n_jobs=s.jobs, return_as="generator_unordered")(
            delayed(fn)(it) for it in todo
        )
        return
    from distributed import as_completed

    with dask_client(s) as client:
        futures = client.map(fn, todo, pure=False, retries=retries)
        for fut in as_completed(futures):
            yield fut.result()
