"""An ordered, bounded, thread-parallel map: decode many files with bounded memory.

OpenImageIO, OpenColorIO, hashlib and most numpy calls release the GIL, so
threads decode images in parallel. At most ``window`` results are in flight or
waiting, whatever the number of items, and they come back in input order.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import TypeVar

import OpenImageIO as oiio

from ..compute.engine import InProcess, cores

T = TypeVar("T")
R = TypeVar("R")


def default_threads() -> int:
    """One thread per core this process may use."""
    return cores()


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
    items not yet started are then cancelled (:meth:`hdt_pipeline.compute.InProcess.map`).
    """
    return InProcess(threads).map(fn, items, window)
