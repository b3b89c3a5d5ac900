"""The BTF angles of directions at surface points, in the toolkit's convention.

Local frame (see :mod:`hdt_pipeline.grids` and the asset contract): ``x = T``
(tangent along +s), ``y = sign * cross(N, T)``, ``z = N``. ``theta`` is the angle
from ``N``; ``phi`` the azimuth of the direction's projection on the tangent
plane, counter-clockwise about ``N`` from ``T``, in [0, 2 pi); ``phi = 0`` along
the normal. Directions below the horizon have ``theta > pi / 2`` (local z < 0)
here; the lookup moves them to the horizon (``_kernels.above_horizon``).
"""

from __future__ import annotations

import numpy as np

from ..grids import from_vector


def unit(v: np.ndarray) -> np.ndarray:
    """Vectors (..., 3) scaled to length 1 (zero vectors stay zero)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0.0, n, 1.0)


def local_frame(normal: np.ndarray, tangent: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """Orthonormal frames (..., 3, 3), rows ``T, B, N`` (``T`` re-orthogonalised to ``N``)."""
    n = unit(normal)
    t = unit(tangent - np.sum(tangent * n, axis=-1, keepdims=True) * n)
    b = np.asarray(sign)[..., None] * np.cross(n, t)
    return np.stack([t, b, n], axis=-2)


def to_local(direction: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """World directions (..., 3) in frames (..., 3, 3): local vectors (..., 3)."""
    return np.einsum("...ij,...j->...i", frame, direction)


def local_angles(direction: np.ndarray, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(theta, phi)`` (...,) float64 of world directions (..., 3) in frames (..., 3, 3)."""
    return from_vector(to_local(direction, frame))
