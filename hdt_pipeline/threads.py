"""One BLAS thread for the numeric work whose sums reach an output.

OpenBLAS splits a product's or a decomposition's sums by its thread count, so
the same inputs give other last bits at 1 and at 2 threads (measured: tall
``(n, d) @ (d, k)`` products in float32 and float64, ``A.T @ v``, ``eigh``,
complex products); the outputs must be the same bytes at any thread count.
BLAS threads buy little here besides: the stages parallelise over blocks,
texels and frames themselves (numba, the compute engine).

OpenBLAS's pthreads build has one thread pool per process, and threadpoolctl
lets only the thread that set a limit first change it (a limit entered by
another thread meanwhile does nothing) and restores the old count on exit. A
limit entered in one worker thread can thus be lifted by it while another
worker still computes: hold it in the thread that starts the parallel work.
``hdt`` does, for the whole command (:func:`hdt_pipeline.cli.main.main`). A
limit reaches only the libraries loaded when it is entered, and a command loads
numpy lazily, so ``hdt`` also sets ``OPENBLAS_NUM_THREADS=1`` before anything
loads OpenBLAS (:func:`one_blas_thread_at_load`; its child processes, Dask
workers included, inherit it). The kernels below take the limit too
(:func:`on_one_blas_thread`), for callers of the Python API; inside a command
that holds it with every OpenBLAS loaded at one thread, :func:`one_blas_thread`
changes nothing and skips threadpoolctl's library scan
(:func:`one_blas_thread_for_command`).
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
from collections.abc import Callable
from typing import ParamSpec, TypeVar

from threadpoolctl import threadpool_limits

P = ParamSpec("P")
R = TypeVar("R")

#: Set by :func:`one_blas_thread_at_load` when it did pin OpenBLAS before its load.
_PINNED_AT_LOAD = False
#: True while :func:`one_blas_thread_for_command` holds the limit.
_COMMAND_HOLDS = False


def one_blas_thread() -> contextlib.AbstractContextManager:
    """A context in which BLAS / LAPACK use one thread (the old count restored after).

    Every BLAS library loaded when it is entered is limited (numpy's and
    scipy's OpenBLAS are two). Inside :func:`one_blas_thread_for_command`, with
    OpenBLAS pinned before it loaded, it does nothing: the command's limit
    already holds, and entering it again costs threadpoolctl's scan of the loaded
    libraries (about 1-2 ms).
    """
    if _COMMAND_HOLDS and _PINNED_AT_LOAD:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def one_blas_thread_at_load() -> None:
    """One OpenBLAS thread for every OpenBLAS this process (or a child) loads from now on.

    OpenBLAS reads ``OPENBLAS_NUM_THREADS`` once, when it loads; a value the caller
    set is replaced, since the thread count must not change the bytes. Does
    nothing once numpy is loaded: :func:`one_blas_thread` limits what is loaded.
    """
    global _PINNED_AT_LOAD
    if "numpy" not in sys.modules:
        os.environ["OPENBLAS_NUM_THREADS"] = "1"
        _PINNED_AT_LOAD = True


@contextlib.contextmanager
def one_blas_thread_for_command():
    """:func:`one_blas_thread` held by the main thread for a whole command.

    Inside it, when :func:`one_blas_thread_at_load` pinned OpenBLAS before it
    loaded (so that a library loaded after the limit was entered runs one thread
    too), every further :func:`one_blas_thread` is a no-op.
    """
    global _COMMAND_HOLDS
    with one_blas_thread():
        _COMMAND_HOLDS = True
        try:
            yield
        finally:
            _COMMAND_HOLDS = False


def on_one_blas_thread(fn: Callable[P, R]) -> Callable[P, R]:
    """Decorator: ``fn`` runs inside :func:`one_blas_thread` (about 2 ms a call, nothing
    inside a command that holds it)."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with one_blas_thread():
            return fn(*args, **kwargs)

    return wrapper
