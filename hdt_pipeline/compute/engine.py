"""The engines: :class:`InProcess` (threads of this process) and :class:`DaskEngine`.

Both have one method, :meth:`Engine.map`: ``fn(item)`` for every item, the
results yielded in input order with at most ``window`` of them computed but
not yet consumed; the caller reduces them in that order, so the bytes a stage
writes do not depend on the engine. Dask is imported only when a
:func:`session` asks for it.
"""

from __future__ import annotations

import contextvars
import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from typing import Any, TypeVar

from ..errors import ComputeError
from .params import ComputeParams, parse_scheduler

T = TypeVar("T")
R = TypeVar("R")


class Engine:
    """Where a stage's tasks run.

    Attributes
    ----------
    name : the scheduler spec it was opened with
    workers : tasks it runs at once (threads, or Dask worker threads)
    local : True for :class:`InProcess` (stages may then share memory with their tasks)
    """

    name: str = "inprocess"
    workers: int = 1
    local: bool = True

    def map(
        self, fn: Callable[[T], R], items: Iterable[T], window: int | None = None
    ) -> Iterator[R]:
        """``fn(item)`` per item, in order; at most ``window`` (default ``2 * workers``) pending.

        ``fn`` must be picklable for a Dask engine. An exception raised by ``fn``
        is re-raised when its result is reached; the rest are then cancelled.
        """
        raise NotImplementedError


class InProcess(Engine):
    """The default: ``threads`` threads of this process (no Dask)."""

    def __init__(self, threads: int = 1) -> None:
        self.workers = max(1, threads)

    def map(self, fn, items, window=None):
        window = max(1, window or 2 * self.workers)
        pending: deque[Future] = deque()
        pool = ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="hdt-task")
        try:
            for item in items:
                pending.append(pool.submit(fn, item))
                if len(pending) >= window:
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


class DaskEngine(Engine):
    """Tasks on a ``dask.distributed`` cluster through ``client``.

    ``fn`` is sent once, as the result of a task the others depend on (not
    pickled per task); a worker lost mid-task has its tasks rerun elsewhere by
    the scheduler, that one included.
    """

    local = False

    def __init__(self, client: Any, name: str) -> None:
        self.client = client
        self.name = name
        self.workers = max(1, sum(client.nthreads().values()))

    def map(self, fn, items, window=None):
        """As :meth:`Engine.map`; a task whose workers kept dying raises :class:`ComputeError`."""
        from distributed import KilledWorker

        window = max(1, window or 2 * self.workers)
        # a task holding fn, not scattered data: a lost copy is recomputed, not lost
        remote_fn = self.client.submit(_identity, fn, pure=False)
        pending: deque = deque()
        try:
            for item in items:
                pending.append(self.client.submit(_call, remote_fn, item, pure=False))
                if len(pending) >= window:
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        except KilledWorker as exc:
            last = getattr(exc.last_worker, "address", exc.last_worker)
            raise ComputeError(
                self.name,
                f"a task ran on {exc.allowed_failures + 1} workers and each died while running "
                f"it (the last: {last}; distributed.scheduler.allowed-failures); the stage "
                "stopped and wrote nothing",
            ) from None
        finally:
            self.client.cancel([*pending, remote_fn])


def _identity(fn: Callable[[T], R]) -> Callable[[T], R]:
    """The task whose result is the stage's function (sent once, kept by the scheduler)."""
    return fn


def _call(fn: Callable[[T], R], item: T) -> R:
    """What a Dask task runs: the scattered function on its item."""
    return fn(item)


_current: contextvars.ContextVar[Engine | None] = contextvars.ContextVar("hdt_engine", default=None)


def current(threads: int = 1) -> Engine:
    """The engine of the enclosing :func:`session`, else ``InProcess(threads)``."""
    return _current.get() or InProcess(threads)


@contextmanager
def session(params: ComputeParams | None = None) -> Iterator[Engine | None]:
    """Make the engine ``params`` names the :func:`current` one in the block.

    ``inprocess`` yields None (each stage picks its own thread count);
    ``threads[:N]`` / ``processes[:N]`` start a local cluster (N workers,
    default one per core) and stop it after; an address connects to an
    existing scheduler and leaves it running.
    """
    params = params or ComputeParams()
    kind, arg = parse_scheduler(params.scheduler)
    if kind == "inprocess":
        yield None
        return
    from distributed import Client, LocalCluster

    if kind == "address":
        cluster, client = None, Client(arg)
    else:
        n = arg or cores()
        processes = kind == "processes"
        cluster = LocalCluster(
            n_workers=n if processes else 1,
            threads_per_worker=1 if processes else n,
            processes=processes,
            dashboard_address=":0",  # a free port: 8787 may be taken
        )
        client = Client(cluster)
    token = _current.set(DaskEngine(client, params.scheduler))
    try:
        yield _current.get()
    finally:
        _current.reset(token)
        client.close()
        if cluster is not None:
            cluster.close()


def cores() -> int:
    """One per core this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
