"""numba's decorators, as every kernel module of the package imports them (#16).

Importing this module first runs :func:`hdt_pipeline.numba_blas.preload`, so that
the first kernel a process loads finds numba's BLAS check satisfied without the
whole of ``scipy.linalg``; a kernel module that takes ``njit`` and ``prange`` from
here cannot load a kernel before that.
"""

from __future__ import annotations

from numba import njit, prange

from .numba_blas import preload

preload()

__all__ = ["njit", "prange"]
