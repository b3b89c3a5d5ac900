"""An ordered, bounded, thread-parallel map: decode many files with bounded memory.

OpenImageIO, OpenColorIO, hashlib and most numpy calls release the GIL, so
threads decode images in parallel. At most ``window`` results are in flight or
waiting, whatever the number of items, and they come back in input order.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")


def default_threads() -> int:
    """One thread per core this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def ordered_map(
    fn: Callable[[T], R], items: Iterable[T], threads: int, window: int | None = None
) -> Iterator[R]:
    """``fn(item)`` for every item, computed by ``threads`` threads, yielded in order.

    Parameters
    ----------
    threads : worker threads (>= 1)
    window : most results submitted but not yet consumed (default ``2 * threads``)

    An exception raised by ``fn`` is re-raised when its result is reached; the
    items not yet started are then cancelled.
    """
    window = max(1, window or 2 * threads)
    pending: deque[Future[R]] = deque()
    it = iter(items)
    pool = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="hdt-decode")
    try:
        for item in it:
            pending.append(pool.submit(fn, item))
            if len(pending) >= window:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
