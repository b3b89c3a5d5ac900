"""numba kernels of the half-float fast path (see :mod:`.halfpath`).

Half pixels travel as their uint16 bit patterns and are converted by the
intrinsics of :mod:`hdt_pipeline.halfbits` (exact to float32, round to nearest
even back to half), which need the CPU's conversion instructions:
:data:`~hdt_pipeline.halfbits.HALF_NATIVE` says whether this CPU has them.
:func:`any_nonfinite` needs no conversion and runs everywhere.
"""

from __future__ import annotations

import numpy as np

from ..halfbits import float_to_half as _float_to_half
from ..halfbits import half_to_float as _half_to_float
from ..jit import njit

_MAGNITUDE = 0x7FFF
_CARRY = 0x0400
_SIGN = 0x8000


@njit(cache=True, nogil=True)
def any_nonfinite(bits):
    """True if any half (given as its bits) is inf or NaN: all exponent bits set.

    bits : (n,) uint16, C-contiguous. A magnitude ``m = b & 0x7FFF`` is >= 0x7C00
    exactly when ``m + 0x0400`` reaches bit 15, so one OR over the array decides
    (a reduction that vectorizes, unlike a max or an early exit).
    """
    acc = np.uint16(0)
    for i in range(bits.size):
        acc |= (bits[i] & _MAGNITUDE) + _CARRY
    return bool(acc & _SIGN)


@njit(cache=True, nogil=True)
def rgb_matrix_to_half(src, m, dst):
    """RGB half pixels through a 3x4 matrix, written as half: OCIO's float32 arithmetic.

    Output channel k is ``((m[k,0] r + m[k,1] g) + m[k,2] b) + m[k,3]`` in float32
    (``m[k,3]`` is the alpha column times alpha = 1): the order OpenColorIO's
    CPU matrix op uses, so the result has the bits of
    ``colour.convert(...).astype(float16)``. A value beyond the half range
    becomes inf (see :func:`any_nonfinite`).

    Parameters
    ----------
    src : (n * 3,) uint16 half bits, RGB interleaved, finite
    m : (3, 4) float32 matrix (row k gives output channel k)
    dst : (n * 3,) uint16, written
    """
    m00, m01, m02, m03 = m[0, 0], m[0, 1], m[0, 2], m[0, 3]
    m10, m11, m12, m13 = m[1, 0], m[1, 1], m[1, 2], m[1, 3]
    m20, m21, m22, m23 = m[2, 0], m[2, 1], m[2, 2], m[2, 3]
    for p in range(src.size // 3):
        i = 3 * p
        r, g, b = _half_to_float(src[i]), _half_to_float(src[i + 1]), _half_to_float(src[i + 2])
        dst[i] = _float_to_half(((m00 * r + m01 * g) + m02 * b) + m03)
        dst[i + 1] = _float_to_half(((m10 * r + m11 * g) + m12 * b) + m13)
        dst[i + 2] = _float_to_half(((m20 * r + m21 * g) + m22 * b) + m23)
