"""numba's decorators, as every kernel module of the package imports them (#16), and
:func:`load_cached`, which loads kernels from numba's cache ahead of their first call.

Importing this module first runs :func:`hdt_pipeline.numba_blas.preload`, so that
the first kernel a process loads finds numba's BLAS check satisfied without the
whole of ``scipy.linalg``; a kernel module that takes ``njit`` and ``prange`` from
here cannot load a kernel before that.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from numba import njit, prange

from .numba_blas import preload

preload()


def load_cached(kernels: Iterable, go_on: Callable[[], bool]) -> int:
    """Load every signature numba's cache holds for each of ``kernels`` (``cache=True``
    dispatchers) from this machine and this source, as long as ``go_on()`` (asked before
    each kernel): their first calls then find them loaded. Nothing is compiled: a
    kernel the cache does not hold is left to its first call. Returns the signatures
    loaded. (Reads numba's cache index, as :func:`~.pipeline.warmup.is_cached` does.)
    """
    loaded = 0
    for kernel in kernels:
        if not go_on():
            break
        cache, codegen = kernel._cache, kernel.targetctx.codegen()
        for key in cache._cache_file._load_index():
            if key == cache._index_key(key[0], codegen) and key[0] not in kernel.overloads:
                kernel.compile(key[0])
                loaded += 1
    return loaded


__all__ = ["load_cached", "njit", "prange"]
