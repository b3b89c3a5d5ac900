"""Calls begun on a worker thread before their results are needed, when there are cores.

The synthesis methods run pieces of work that do not depend on each other side
by side: while the caller goes on, the next piece runs on one worker thread.
Whether there is a worker is numba's thread count (``NUMBA_NUM_THREADS``, the
cores the caller gave the process): above one there is; at one every call runs
in the caller when its result is asked for. Either way the results are the
same bytes, so a call must depend only on its own arguments (its own random
generators seeded from them), and it must not change OpenBLAS's thread count:
a caller whose calls use BLAS holds :func:`~hdt_pipeline.threads.one_blas_thread`
around the :class:`Prefetcher` (a limit entered on the worker could lift the
caller's on leaving it).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor

import numba

from ..progress import ProgressFn


class Cancelled(Exception):
    """Raised inside a call cancelled by :meth:`Prefetcher.cancel`, at its next progress report."""


def cores_to_spare() -> bool:
    """True when numba may run more than one thread: a worker thread has a core of its own."""
    return numba.get_num_threads() > 1


class Prefetcher:
    """One worker thread running one call at a time (see the module docstring).

    A context manager: leaving it cancels a call still running and waits for it.
    """

    def __init__(self) -> None:
        self._pool = ThreadPoolExecutor(1, "hdt-prefetch") if cores_to_spare() else None
        self._call: tuple | None = None
        self._job: Future | None = None
        self._value: tuple = ()  # the last call's value, once taken
        self._stop = threading.Event()

    def start(self, fn: Callable, *args) -> None:
        """Begin ``fn(*args)``. A call begun before and not taken is cancelled."""
        self._begin(fn, args, None, False)

    def start_reporting(self, fn: Callable, *args, progress: ProgressFn | None = None) -> None:
        """Begin ``fn(*args, report)``, a call that reports its progress and can be
        cancelled: ``report`` is ``progress`` when the call runs in the caller and, on
        the worker, a callback that raises :class:`Cancelled` once :meth:`cancel` is
        called (the progress is not reported from there)."""
        self._begin(fn, args, progress, True)

    def _begin(self, fn: Callable, args: tuple, progress, reporting: bool) -> None:
        self.cancel()
        if self._pool is None:
            self._call = (fn, (*args, progress) if reporting else args)
            return
        self._stop = stop = threading.Event()

        def cancel_point(done: int, total: int, message: str) -> None:
            if stop.is_set():
                raise Cancelled

        self._job = self._pool.submit(fn, *((*args, cancel_point) if reporting else args))

    def result(self):
        """The value of the call last begun (computed now when there is no worker; the
        same value again when asked again)."""
        if self._call is not None:
            (fn, args), self._call = self._call, None
            self._value = (fn(*args),)
        elif self._job is not None:
            job, self._job = self._job, None
            self._value = (job.result(),)
        elif not self._value:
            raise RuntimeError("no call was begun")
        return self._value[0]

    def cancel(self) -> None:
        """Drop the call last begun: it stops at its next progress report."""
        self._call, self._value = None, ()
        if self._job is not None:
            self._stop.set()
            with contextlib.suppress(Cancelled):
                self._job.result()
            self._job = None

    def __enter__(self) -> Prefetcher:
        return self

    def __exit__(self, *exc) -> None:
        self.cancel()
        if self._pool is not None:
            self._pool.shutdown()
