"""The half-float fast path: half files into a float16 store without a float32 image.

Most captures are half EXR converted by a pure matrix (Linear Rec.709 ->
ACEScg) or not at all (already in the working space). Decoding those as half
and converting the bits in one pass costs a fraction of decoding to float32 and
running OCIO, and gives the same bits:

- same space (OCIO's processor is a no-op): the file's bits are stored as they
  are, after a check for inf/NaN;
- RGB through a single offset-free matrix: :func:`rgb_matrix` extracts it from
  the optimized OCIO processor and accepts it only if the kernel reproduces
  OCIO's own float32 results bit for bit on probe pixels.

Anything else (exposure, resampling, alpha with a matrix, curves such as the
sRGB encoding) takes the general path.

The pass is one of two of the same bits (:class:`HalfOps`): numba kernels
(:mod:`._kernels`) on a CPU with hardware half conversion for an ingest of at
least :data:`KERNEL_VALUES` half values or in a process that loaded numba
already (:func:`wants_kernels`), else numpy (:mod:`._half_numpy`), so that a
small ingest neither imports numba nor loads its kernels (#16).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import cache
from typing import NamedTuple

import numpy as np
import PyOpenColorIO as ocio

from ..colour import convert, load_config
from . import _half_numpy

#: Probe pixels: the unit vectors, grey, and random values over the half range.
_PROBE_SEED = 20261213
_PROBE_PIXELS = 4096
#: Half values (images x texels x channels) from which an ingest takes numba's
#: kernels: below, numpy's extra 7.5 ns a value costs less than numba's import
#: and kernel loads (0.3-0.4 s a process; 361 images of 128 x 128 RGB are 17.7M).
KERNEL_VALUES = 2**25


class HalfOps(NamedTuple):
    """The fast path's two operations (see :mod:`._kernels` for their contracts)."""

    any_nonfinite: Callable[[np.ndarray], bool]
    rgb_matrix_to_half: Callable[[np.ndarray, np.ndarray, np.ndarray], None]


NUMPY_OPS = HalfOps(_half_numpy.any_nonfinite, _half_numpy.rgb_matrix_to_half)


@cache
def half_ops(kernels: bool) -> HalfOps:
    """numba's kernels when ``kernels`` and the CPU converts halves in hardware
    (:data:`~hdt_pipeline.halfbits.HALF_NATIVE`; without, they would call a routine
    numba does not link), else :data:`NUMPY_OPS`. Imports numba only for the kernels."""
    if kernels:
        from ..halfbits import HALF_NATIVE

        if HALF_NATIVE:
            from . import _kernels

            return HalfOps(_kernels.any_nonfinite, _kernels.rgb_matrix_to_half)
    return NUMPY_OPS


def wants_kernels(values: int) -> bool:
    """True when an ingest of ``values`` half values should take the kernels: at least
    :data:`KERNEL_VALUES`, or numba already imported by an earlier stage of this
    process (``hdt run``, ``hdt demo``), where the kernels cost only their loads."""
    return values >= KERNEL_VALUES or "numba" in sys.modules


def _processor(config: str, src: str, dst: str) -> ocio.Processor:
    return (
        load_config(config).getProcessor(src, dst).getOptimizedProcessor(ocio.OPTIMIZATION_DEFAULT)
    )


@cache
def is_identity(config: str, src: str, dst: str) -> bool:
    """True when converting ``src`` to ``dst`` changes nothing (OCIO's processor is a no-op)."""
    return src == dst or _processor(config, src, dst).isNoOp()


@cache
def is_matrix(config: str, src: str, dst: str) -> bool:
    """True when ``src`` -> ``dst`` is linear: a no-op or one offset-free matrix
    (so it commutes with resampling)."""
    if is_identity(config, src, dst):
        return True
    group = list(_processor(config, src, dst).createGroupTransform())
    return (
        len(group) == 1
        and isinstance(group[0], ocio.MatrixTransform)
        and not any(group[0].getOffset())
    )


def _probe() -> np.ndarray:
    """(n, 3) float16 probe pixels, finite, of every sign and magnitude."""
    rng = np.random.default_rng(_PROBE_SEED)
    mags = 2.0 ** rng.uniform(-24, 15.9, (_PROBE_PIXELS, 3))
    values = np.where(rng.random((_PROBE_PIXELS, 3)) < 0.2, -mags, mags)
    fixed = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [0, 0, 0], [0.18] * 3])
    return np.concatenate([fixed, values]).astype(np.float16)


@cache
def rgb_matrix(config: str, src: str, dst: str, ops: HalfOps = NUMPY_OPS) -> np.ndarray | None:
    """(3, 4) float32 matrix for ``ops.rgb_matrix_to_half``, or None.

    None unless the optimized processor is one matrix without offset and ``ops``
    reproduce OCIO's results (cast to half) exactly on probe pixels.
    """
    group = list(_processor(config, src, dst).createGroupTransform())
    if len(group) != 1 or not isinstance(group[0], ocio.MatrixTransform):
        return None
    if any(group[0].getOffset()):
        return None
    m = np.array(group[0].getMatrix(), dtype=np.float64).reshape(4, 4)[:3].astype(np.float32)
    probe = _probe()
    got = np.empty_like(probe)
    ops.rgb_matrix_to_half(probe.view(np.uint16).reshape(-1), m, got.view(np.uint16).reshape(-1))
    with np.errstate(over="ignore"):
        want = convert(probe.astype(np.float32), src, dst, config).astype(np.float16)
    return m if np.array_equal(got.view(np.uint16), want.view(np.uint16)) else None


def half_to_half(
    pixels: np.ndarray,
    config: str,
    src: str,
    dst: str,
    out: np.ndarray,
    ops: HalfOps = NUMPY_OPS,
) -> bool:
    """Convert float16 pixels from ``src`` to ``dst`` into ``out`` by the fast path.

    Parameters
    ----------
    pixels : (H, W, C) float16
    out : (H, W, C) float16, C-contiguous (written in place)
    ops : the pass's operations (:func:`half_ops`); the same bits either way

    Returns
    -------
    True when ``out`` holds the result; False when the general path must take
    the image: no fast path for this conversion, or the input holds inf/NaN, or
    a converted value exceeds the half range (the general path names them).
    """
    bits = np.ascontiguousarray(pixels).view(np.uint16).reshape(-1)
    identity = is_identity(config, src, dst)
    m = None if identity or pixels.shape[-1] != 3 else rgb_matrix(config, src, dst, ops)
    if (not identity and m is None) or ops.any_nonfinite(bits):
        return False
    if identity:
        out[...] = pixels
        return True
    out_bits = out.view(np.uint16).reshape(-1)
    ops.rgb_matrix_to_half(bits, m, out_bits)
    return not ops.any_nonfinite(out_bits)
