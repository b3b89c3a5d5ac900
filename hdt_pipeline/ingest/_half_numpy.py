"""numpy twins of the half-float fast path's kernels (:mod:`._kernels`), bit for bit.

For a small ingest: importing numba and loading its two kernels costs a process
0.3-0.4 s, more than numpy spends on a few hundred images (about 8 ns a value
against the kernel's 0.4 ns). The same float32 operations in the same order,
and numpy's float32 -> float16 cast rounds to nearest even and overflows to inf
as the CPU's conversion does, so the stored bits are the kernels' (the tests
hold both to one plain loop). No hardware half conversion is needed.
"""

from __future__ import annotations

import numpy as np

_EXPONENT = 0x7C00


def any_nonfinite(bits: np.ndarray) -> bool:
    """True if any half (given as its bits) is inf or NaN: all exponent bits set.

    bits : (n,) uint16
    """
    return bool(np.any((bits & _EXPONENT) == _EXPONENT))


def rgb_matrix_to_half(src: np.ndarray, m: np.ndarray, dst: np.ndarray) -> None:
    """RGB half pixels through a 3x4 matrix, written as half (see
    :func:`._kernels.rgb_matrix_to_half`: ``((m[k,0] r + m[k,1] g) + m[k,2] b) + m[k,3]``
    in float32).

    Parameters
    ----------
    src : (n * 3,) uint16 half bits, RGB interleaved, finite
    m : (3, 4) float32 matrix (row k gives output channel k)
    dst : (n * 3,) uint16, written
    """
    rgb = src.view(np.float16).reshape(-1, 3).astype(np.float32)
    out = dst.view(np.float16).reshape(-1, 3)
    acc = np.empty(rgb.shape[0], np.float32)
    term = np.empty_like(acc)
    with np.errstate(over="ignore"):
        for k in range(3):
            np.multiply(rgb[:, 0], m[k, 0], out=acc)
            for c in (1, 2):
                np.multiply(rgb[:, c], m[k, c], out=term)
                acc += term
            acc += m[k, 3]
            out[:, k] = acc
