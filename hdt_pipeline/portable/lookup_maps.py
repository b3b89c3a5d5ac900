"""Condition lookup as textures: the barycentric taps of a direction set over the hemisphere.

:class:`~hdt_pipeline.lookup.conditions.Barycentric` blends 3 view taps x 3 light
taps; each triple comes from a triangulation of one direction set on the polar
plane (:func:`hdt_pipeline.grids.polar_plane`, radius = theta). A *direction
map* holds, for one set, what :meth:`DirectionTriangulation.locate` answers for
every direction of the hemisphere, sampled on a square texture over the polar
plane:

texel ``(row, col)`` of an ``n x n`` map has its centre at
``x = ((col + 0.5) / n * 2 - 1) * pi / 2``, ``y = (1 - (row + 0.5) / n * 2) * pi / 2``
(row 0 at the top, +y up); the direction there is ``theta = min(hypot(x, y), pi / 2)``,
``phi = atan2(y, x)``.

Channels (float32):

0-2 ``tap0, tap1, tap2``: vertex indices into the set (exact integers);
3-4 ``w0, w1``: their weights at the texel centre (``w2 = 1 - w0 - w1``);
5-8 ``dw0/dx, dw1/dx, dw0/dy, dw1/dy``: the weights' gradient over the polar plane.

Inside a triangle barycentric weights are affine in ``(x, y)``, and so is the
projection on a hull edge outside the hull: a reader that takes the nearest
texel and evaluates ``w = w(centre) + gradient . (p - centre)``, clips the
weights to [0, 1] and renormalises gets the lookup's weights exactly, except in
texels that straddle a triangle edge (measured by :func:`map_error`). The
gradient is a one-sided difference of ``locate`` itself (zero where the taps
change within the step), so the maps follow whatever triangulation rule the
lookup module implements.
"""

from __future__ import annotations

import numpy as np

from ..grids import to_vector
from ..lookup.conditions import DirectionTriangulation

#: Channels of a direction map (see the module docstring).
CHANNELS = ("tap0", "tap1", "tap2", "w0", "w1", "dw0dx", "dw1dx", "dw0dy", "dw1dy")
HALF_PI = 0.5 * np.pi
#: polar-plane step of the one-sided differences (radians)
STEP = 1e-6


def texel_centres(n: int) -> np.ndarray:
    """(n, n, 2) float64 polar-plane positions ``(x, y)`` of the texel centres."""
    c = ((np.arange(n) + 0.5) / n * 2.0 - 1.0) * HALF_PI
    x, y = np.meshgrid(c, -c, indexing="xy")
    return np.stack([x, y], axis=-1)


def plane_vectors(xy: np.ndarray) -> np.ndarray:
    """Polar-plane positions (..., 2) -> unit vectors (..., 3), clamped to the horizon."""
    theta = np.minimum(np.hypot(xy[..., 0], xy[..., 1]), HALF_PI)
    phi = np.arctan2(xy[..., 1], xy[..., 0])
    return to_vector(theta, phi)


def _same_taps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.all(a == b, axis=-1)


def direction_map(tri: DirectionTriangulation, n: int) -> np.ndarray:
    """The direction map of a triangulated set: (n, n, 9) float32 (see :data:`CHANNELS`)."""
    xy = texel_centres(n).reshape(-1, 2)
    idx, w = tri.locate(plane_vectors(xy))
    grads = []
    for axis in (0, 1):
        step = np.zeros(2)
        step[axis] = STEP
        fwd_i, fwd_w = tri.locate(plane_vectors(xy + step))
        bwd_i, bwd_w = tri.locate(plane_vectors(xy - step))
        g = np.zeros((xy.shape[0], 2))
        ok_f = _same_taps(fwd_i, idx)
        ok_b = _same_taps(bwd_i, idx) & ~ok_f
        g[ok_f] = (fwd_w[ok_f, :2] - w[ok_f, :2]) / STEP
        g[ok_b] = (w[ok_b, :2] - bwd_w[ok_b, :2]) / STEP
        # outside the disk the direction is clamped: the weights do not change there
        g[np.hypot(xy[:, 0], xy[:, 1]) > HALF_PI] = 0.0
        grads.append(g)
    out = np.concatenate([idx.astype(np.float64), w[:, :2], grads[0], grads[1]], axis=1)
    return out.reshape(n, n, len(CHANNELS)).astype(np.float32)


def sample_map(dmap: np.ndarray, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What a shader reads from a direction map for unit vectors (m, 3) with z >= 0.

    Nearest texel, affine weights, clipped to [0, 1] and renormalised: the
    reference of ``hdt_btf.osl``'s ``direction_taps``. Returns taps (m, 3) int64
    and weights (m, 3) float64.
    """
    n = dmap.shape[0]
    v = np.asarray(vectors, dtype=np.float64)
    rho = np.hypot(v[:, 0], v[:, 1])
    theta = np.arctan2(rho, np.maximum(v[:, 2], 0.0))
    scale = np.where(rho > 0.0, theta / np.where(rho > 0.0, rho, 1.0), 0.0)
    x, y = v[:, 0] * scale, v[:, 1] * scale
    col = np.clip(np.floor((x / HALF_PI + 1.0) * 0.5 * n), 0, n - 1).astype(np.int64)
    row = np.clip(np.floor((1.0 - y / HALF_PI) * 0.5 * n), 0, n - 1).astype(np.int64)
    t = dmap[row, col].astype(np.float64)
    cx = ((col + 0.5) / n * 2.0 - 1.0) * HALF_PI
    cy = (1.0 - (row + 0.5) / n * 2.0) * HALF_PI
    w0 = t[:, 3] + t[:, 5] * (x - cx) + t[:, 7] * (y - cy)
    w1 = t[:, 4] + t[:, 6] * (x - cx) + t[:, 8] * (y - cy)
    w = np.clip(np.stack([w0, w1, 1.0 - w0 - w1], axis=1), 0.0, 1.0)
    w /= w.sum(axis=1, keepdims=True)
    return np.rint(t[:, :3]).astype(np.int64), w


def map_error(tri: DirectionTriangulation, dmap: np.ndarray, vectors: np.ndarray) -> dict:
    """How far the map's weights are from ``tri.locate`` at unit vectors (m, 3).

    The error of a query is the L1 distance of the two weight vectors over the
    set's vertices (0: same blend; 2: disjoint). Returns ``mean``, ``p99``,
    ``max`` and ``fraction_over_1e-3`` (of the queries).
    """
    ref_i, ref_w = tri.locate(np.ascontiguousarray(vectors, dtype=np.float64))
    got_i, got_w = sample_map(dmap, vectors)
    m = vectors.shape[0]
    n_vert = max(int(tri.vertices.shape[0]), 1)
    dense = np.zeros((m, n_vert))
    rows = np.repeat(np.arange(m), 3)
    np.add.at(dense, (rows, ref_i.ravel()), ref_w.ravel())
    np.add.at(dense, (rows, got_i.ravel()), -got_w.ravel())
    err = np.abs(dense).sum(axis=1)
    return {
        "mean": float(err.mean()),
        "p99": float(np.quantile(err, 0.99)),
        "max": float(err.max()),
        "fraction_over_1e-3": float(np.mean(err > 1e-3)),
    }
