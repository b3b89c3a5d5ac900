"""The half-float fast path: half files into a float16 store without a float32 image.

Most captures are half EXR converted by a pure matrix (Linear Rec.709 ->
ACEScg) or not at all (already in the working space). Decoding those as half
and converting the bits in one numba pass (:mod:`._kernels`) costs a fraction
of decoding to float32 and running OCIO, and gives the same bits:

- same space (OCIO's processor is a no-op): the file's bits are stored as they
  are, after a check for inf/NaN;
- RGB through a single offset-free matrix: :func:`rgb_matrix` extracts it from
  the optimized OCIO processor and accepts it only if the kernel reproduces
  OCIO's own float32 results bit for bit on probe pixels.

Anything else (exposure, resampling, alpha with a matrix, curves such as the
sRGB encoding, a CPU without hardware half conversion) takes the general path.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import PyOpenColorIO as ocio

from ..colour import convert, load_config
from ..halfbits import HALF_NATIVE
from ._kernels import any_nonfinite, rgb_matrix_to_half

#: Probe pixels: the unit vectors, grey, and random values over the half range.
_PROBE_SEED = 20261213
_PROBE_PIXELS = 4096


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
def rgb_matrix(config: str, src: str, dst: str) -> np.ndarray | None:
    """(3, 4) float32 matrix for :func:`._kernels.rgb_matrix_to_half`, or None.

    None unless the optimized processor is one matrix without offset and the
    kernel reproduces OCIO's results (cast to half) exactly on probe pixels.
    """
    if not HALF_NATIVE:
        return None
    group = list(_processor(config, src, dst).createGroupTransform())
    if len(group) != 1 or not isinstance(group[0], ocio.MatrixTransform):
        return None
    if any(group[0].getOffset()):
        return None
    m = np.array(group[0].getMatrix(), dtype=np.float64).reshape(4, 4)[:3].astype(np.float32)
    probe = _probe()
    got = np.empty_like(probe)
    rgb_matrix_to_half(probe.view(np.uint16).reshape(-1), m, got.view(np.uint16).reshape(-1))
    with np.errstate(over="ignore"):
        want = convert(probe.astype(np.float32), src, dst, config).astype(np.float16)
    return m if np.array_equal(got.view(np.uint16), want.view(np.uint16)) else None


def half_to_half(pixels: np.ndarray, config: str, src: str, dst: str, out: np.ndarray) -> bool:
    """Convert float16 pixels from ``src`` to ``dst`` into ``out`` by the fast path.

    Parameters
    ----------
    pixels : (H, W, C) float16
    out : (H, W, C) float16, C-contiguous (written in place)

    Returns
    -------
    True when ``out`` holds the result; False when the general path must take
    the image: no fast path for this conversion, or the input holds inf/NaN, or
    a converted value exceeds the half range (the general path names them).
    """
    bits = np.ascontiguousarray(pixels).view(np.uint16).reshape(-1)
    identity = is_identity(config, src, dst)
    m = None if identity or pixels.shape[-1] != 3 else rgb_matrix(config, src, dst)
    if (not identity and m is None) or any_nonfinite(bits):
        return False
    if identity:
        out[...] = pixels
        return True
    out_bits = out.view(np.uint16).reshape(-1)
    rgb_matrix_to_half(bits, m, out_bits)
    return not any_nonfinite(out_bits)
