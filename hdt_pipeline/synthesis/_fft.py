"""SciPy's FFTs, the same bits, without importing ``scipy.fft``.

The quilting search (:mod:`.overlap`) transforms in single precision with
SciPy's pocketfft; ``numpy.fft`` computes in double precision and rounds, which
gives other bits and can change which candidates a patch draws from. Importing
``scipy.fft`` costs more CPU than a 512 x 512 quilt's transforms (its package
imports ``scipy.special`` and SciPy's array-API layer), while the functions it
ends in are one compiled module, ``scipy.fft._pocketfft.pypocketfft``, which
imports nothing of SciPy. :func:`pocketfft` loads that module from SciPy's
folder directly (the ordinary import, package and all, where the file is not
there), and the functions below make the calls ``scipy.fft``'s do for numpy
arrays (the same zero padding, normalisation flag and one thread), so they
return the same bytes (``tests/test_synthesis_kernels.py`` compares them).
"""

from __future__ import annotations

import functools
import importlib
import sys
from types import ModuleType

import numpy as np

from ..scipy_alone import load_alone

#: SciPy's compiled pocketfft (the file ``fft/_pocketfft/pypocketfft*.so`` of SciPy's folder).
MODULE = "scipy.fft._pocketfft.pypocketfft"
#: pocketfft's normalisation flags: none, and 1 / n (what scipy.fft's inverses use).
_NO_NORM, _BY_N = 0, 2
#: scipy.fft's default number of threads.
_WORKERS = 1


@functools.cache
def pocketfft() -> ModuleType:
    """``scipy.fft._pocketfft.pypocketfft``, loaded without the ``scipy.fft`` package."""
    return sys.modules.get(MODULE) or load_alone(MODULE) or importlib.import_module(MODULE)


def _padded(x: np.ndarray, n: int, axis: int) -> np.ndarray:
    """``x`` cut or zero-padded to ``n`` along ``axis``, as scipy.fft does before transforming."""
    if x.shape[axis] >= n:
        return x[(slice(None),) * axis + (slice(0, n),)]
    shape = list(x.shape)
    shape[axis] = n
    out = np.zeros(shape, x.dtype)
    out[(slice(None),) * axis + (slice(0, x.shape[axis]),)] = x
    return out


def rfft(x: np.ndarray, n: int, axis: int, out: np.ndarray | None = None) -> np.ndarray:
    """``scipy.fft.rfft(x, n=n, axis=axis)`` for a real array and ``axis >= 0``.

    ``out``, where given, receives the result (complex, of the result's shape and
    precision): no array is allocated when ``x`` already holds ``n`` values along ``axis``.
    """
    return pocketfft().r2c(_padded(x, n, axis), (axis,), True, _NO_NORM, out, _WORKERS)


def fft(x: np.ndarray, n: int, axis: int, out: np.ndarray | None = None) -> np.ndarray:
    """``scipy.fft.fft(x, n=n, axis=axis)`` for a complex array and ``axis >= 0`` (``out``:
    as :func:`rfft`'s)."""
    return pocketfft().c2c(_padded(x, n, axis), (axis,), True, _NO_NORM, out, _WORKERS)


def rfft2(x: np.ndarray) -> np.ndarray:
    """``scipy.fft.rfft2(x)``: over the last two axes of a real array."""
    axes = (x.ndim - 2, x.ndim - 1)
    return pocketfft().r2c(x, axes, True, _NO_NORM, None, _WORKERS)


def irfft2(x: np.ndarray, s: tuple[int, int]) -> np.ndarray:
    """``scipy.fft.irfft2(x, s=s)`` for a complex array of shape ``(..., s[0], s[1] // 2 + 1)``."""
    if tuple(x.shape[-2:]) != (s[0], s[1] // 2 + 1):
        raise ValueError(f"expected (..., {s[0]}, {s[1] // 2 + 1}) spectra, got {x.shape}")
    axes = (x.ndim - 2, x.ndim - 1)
    return pocketfft().c2r(x, axes, s[1], False, _BY_N, None, _WORKERS)
