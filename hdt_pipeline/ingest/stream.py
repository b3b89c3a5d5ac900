"""An ordered, bounded, thread-parallel map: decode many files with bounded memory.

OpenImageIO, OpenColorIO, hashlib and most numpy calls release the GIL, so
threads decode images in parallel. At most ``window`` results are in flight or
waiting, whatever the number of items, and they come back in input order.
"""

from __future__ import annotations

import os
import threading
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

import OpenImageIO as oiio

T = TypeVar("T")
R = TypeVar("R")


def default_threads() -> int:
    """One thread per core this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


_oiio_lock = threading.Lock()
_oiio_holders = 0
_oiio_saved = 0


@contextmanager
def one_oiio_thread() -> Iterator[None]:
    """OpenImageIO's global ``threads`` attribute set to 1 in the block, restored after.

    Each decode then stays in its calling thread: with our own decoding threads
    (one per core), OIIO's pool only adds hand-offs (``hdt bench ingest``). The
    attribute is process-wide; overlapping blocks (threads, nesting) restore
    it when the last one ends.
    """
    global _oiio_holders, _oiio_saved
    with _oiio_lock:
        if _oiio_holders == 0:
            _oiio_saved = oiio.get_int_attribute("threads")
            oiio.attribute("threads", 1)
        _oiio_holders += 1
    try:
        yield
    finally:
        with _oiio_lock:
            _oiio_holders -= 1
            if _oiio_holders == 0:
                oiio.attribute("threads", _oiio_saved)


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
