"""Numba kernels of the format readers: factor dot products straight from the file's scalars.

numba cannot take float16 arrays, so half planes come in as their ``uint16`` bit
patterns and are decoded through a 65,536-entry float32 table (one gather per
scalar, no float32 copy of the plane).

The kernels are serial: a read of one to a few conditions is a few million
multiply-adds (about 3 ms a channel at 400 x 400 px, K = 32), less than what a
thread pool costs to wake on a shared machine, and a serial sum is the same
at any thread count. They release the GIL, so the ingest's decoding threads
read conditions side by side.
"""

from __future__ import annotations

import numpy as np

from ..jit import njit

#: float32 value of every float16 bit pattern, (65536,) float32.
HALF_TABLE = np.arange(65536, dtype=np.uint16).view(np.float16).astype(np.float32)


@njit(fastmath=True, cache=True, nogil=True)
def dot_half_rows(
    bits: np.ndarray, table: np.ndarray, weights: np.ndarray, out: np.ndarray
) -> None:
    """``out[j, p] = sum_k half(bits[p, k]) * weights[j, k]``.

    Parameters
    ----------
    bits : (P, K) uint16, the half scalars of S*V (any alignment or strides)
    table : (65536,) float32, :data:`HALF_TABLE`
    weights : (b, K) float32, rows of U already decoded
    out : (b, P) float32, written
    """
    n_rows, k_count = bits.shape
    for p in range(n_rows):
        for j in range(weights.shape[0]):
            s = np.float32(0.0)
            for k in range(k_count):
                s += table[bits[p, k]] * weights[j, k]
            out[j, p] = s


@njit(fastmath=True, cache=True, nogil=True)
def dot_rows(factors: np.ndarray, weights: np.ndarray, out: np.ndarray) -> None:
    """``out[j, p] = sum_k factors[p, k] * weights[j, k]`` for float32/float64 ``factors``.

    Parameters
    ----------
    factors : (P, K) float32 or float64, S*V as stored (any alignment or strides)
    weights : (b, K) float32
    out : (b, P) float32, written (accumulated in float32)
    """
    n_rows, k_count = factors.shape
    for p in range(n_rows):
        for j in range(weights.shape[0]):
            s = np.float32(0.0)
            for k in range(k_count):
                s += np.float32(factors[p, k]) * weights[j, k]
            out[j, p] = s
