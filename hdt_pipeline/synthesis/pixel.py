"""Pixel-based synthesis: multi-resolution neighbourhood matching with k-coherence.

In the spirit of Wei & Levoy (multi-resolution neighbourhood search),
Ashikhmin (candidates from the neighbours' sources) and Tong et al.
(k-coherence: each candidate brings the k exemplar texels whose neighbourhoods
are most like its own).

The exemplar features are reduced to a pyramid (2x2 box filter per level).
Synthesis starts from random sources at the coarsest level, which is first
grown in scan-line order with causal neighbourhoods (Wei & Levoy); each finer
level inherits the coordinates of its parent (``2 * parent + child offset``),
and every level is corrected by sweeps of :func:`refine_pixels` with full
neighbourhoods over all output texels in raster order (``passes`` sweeps in
all, the causal one included). Everything after the seeded initialisation is
deterministic and sequential.

Every candidate pays ``coherence`` (times the distance of two unrelated texels)
for each neighbour it does not continue, so that a texel leaves the run of its
neighbours only for a clearly better match (Ashikhmin's coherence preference;
Hertzmann et al.'s kappa). Without it, near-ties on a regular texture are won
by jumps to look-alike texels (a neighbourhood far smaller than the period
cannot tell them apart), and the tile fragments into small copies with a seam
between each.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from ..progress import ProgressFn, report
from ._kernels import refine_pixels
from .features import principal_components

if TYPE_CHECKING:
    from .params import SynthesisParams

#: Leading feature channels the k-coherence neighbourhoods are built from
#: (analysis features come strongest first).
KCOH_CHANNELS = 4
#: Dimensions neighbourhood vectors are reduced to before the k-nearest search.
KCOH_DIMS = 8
#: The coarsest pyramid level keeps at least this many texels per side.
MIN_LEVEL_SIDE = 16


def pyramid(feats: np.ndarray, levels: int) -> list[np.ndarray]:
    """Feature pyramid: level 0 is ``feats``, each next one 2x2 box-averaged.

    Returns
    -------
    list of (H_l, W_l, K) float32, at most ``levels`` long; stops before a side
    would drop below :data:`MIN_LEVEL_SIDE`.
    """
    out = [np.ascontiguousarray(feats, dtype=np.float32)]
    while len(out) < levels and min(out[-1].shape[:2]) // 2 >= MIN_LEVEL_SIDE:
        f = out[-1]
        h, w = (f.shape[0] // 2) * 2, (f.shape[1] // 2) * 2
        f = f[:h, :w]
        down = 0.25 * (f[0::2, 0::2] + f[1::2, 0::2] + f[0::2, 1::2] + f[1::2, 1::2])
        out.append(np.ascontiguousarray(down, dtype=np.float32))
    return out


def neighbourhood_vectors(feats: np.ndarray, radius: int) -> np.ndarray:
    """Each texel's (2r+1)^2 neighbourhood, edge-clamped, as one row: (H*W, (2r+1)^2 K)."""
    h, w, k = feats.shape
    pad = np.pad(feats, ((radius, radius), (radius, radius), (0, 0)), mode="edge")
    side = 2 * radius + 1
    parts = [pad[dy : dy + h, dx : dx + w] for dy in range(side) for dx in range(side)]
    return np.concatenate(parts, axis=2).reshape(h * w, side * side * k)


def k_coherence(feats: np.ndarray, k: int, radius: int) -> np.ndarray:
    """The k interior exemplar texels whose neighbourhoods are nearest each texel's own.

    Neighbourhoods of the :data:`KCOH_CHANNELS` leading feature channels are
    reduced to :data:`KCOH_DIMS` principal components and searched exactly in
    that space (k-d tree); a texel is never its own neighbour. Only texels at
    least ``radius`` from the exemplar border are proposed (all texels when the
    exemplar is too small for that): their neighbourhoods are genuine rather
    than edge-clamped, and a coherent run continued from them stays inside the
    exemplar. Without this, the sets of border texels name other border texels,
    every continuation across the border falls outside, and runs that reach
    the border restart at random. The sets only propose candidates: the
    matching itself compares all channels.

    Returns
    -------
    (H, W, k) int32 flat indices ``row * W + col``; (H, W, 0) when k = 0.
    """
    h, w = feats.shape[:2]
    if k == 0:
        return np.zeros((h, w, 0), np.int32)
    lead = np.ascontiguousarray(feats[:, :, :KCOH_CHANNELS])
    # on one BLAS thread (the PCA's): the products are too small to share, and
    # OpenBLAS's idle threads would spin for the rest of the call
    vec = principal_components(neighbourhood_vectors(lead, radius), KCOH_DIMS)
    m = radius if min(h, w) - 2 * radius >= 2 else 0
    rows, cols = np.meshgrid(np.arange(m, h - m), np.arange(m, w - m), indexing="ij")
    pool = (rows * w + cols).ravel()
    kk = min(k + 1, pool.size)
    _, found = cKDTree(vec[pool]).query(vec, k=kk, workers=-1)
    idx = pool[np.asarray(found, dtype=np.int64).reshape(h * w, kk)]
    self_idx = np.arange(h * w)[:, None]
    # drop the texel itself (or, when it is not in the pool or duplicates hid
    # it, the farthest neighbour)
    order = np.argsort(idx == self_idx, axis=1, kind="stable")[:, : kk - 1]
    out = np.take_along_axis(idx, order, axis=1)
    if out.shape[1] < k:  # tiny exemplars: repeat the nearest
        out = np.concatenate([out] + [out[:, :1]] * (k - out.shape[1]), axis=1)
    return out.reshape(h, w, k).astype(np.int32)


def raster(height: int, width: int) -> np.ndarray:
    """Every texel of a (height, width) grid in raster order: (height*width, 2) int32."""
    rows, cols = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    return np.stack([rows.ravel(), cols.ravel()], axis=1).astype(np.int32)


def upsample(smap: np.ndarray, height: int, width: int, exemplar: tuple[int, int]) -> np.ndarray:
    """Child coordinates ``2 * parent + (dy, dx)``, clamped into the finer exemplar.

    Returns
    -------
    (height, width, 2) int32.
    """
    ys, xs = np.arange(height), np.arange(width)
    parent = smap[(ys // 2)[:, None], (xs // 2)[None, :]].astype(np.int64)
    child = 2 * parent
    child[..., 0] += (ys % 2)[:, None]
    child[..., 1] += (xs % 2)[None, :]
    child[..., 0] = np.clip(child[..., 0], 0, exemplar[0] - 1)
    child[..., 1] = np.clip(child[..., 1], 0, exemplar[1] - 1)
    return child.astype(np.int32)


def pixel(
    feats: np.ndarray, params: SynthesisParams, progress: ProgressFn | None = None
) -> tuple[np.ndarray, SynthesisParams]:
    """Multi-resolution k-coherent pixel synthesis: (height, width, 2) int32 source map,
    and ``params`` (nothing is chosen automatically)."""
    rng = np.random.default_rng(params.seed)
    levels = pyramid(feats, params.levels)
    top = len(levels) - 1
    shape = [
        (math.ceil(params.height / 2**lvl), math.ceil(params.width / 2**lvl))
        for lvl in range(len(levels))
    ]
    ho, wo = shape[top]
    h, w = levels[top].shape[:2]
    smap = np.stack([rng.integers(0, h, (ho, wo)), rng.integers(0, w, (ho, wo))], axis=-1).astype(
        np.int32
    )
    total = len(levels) * params.passes
    # the features have unit mean energy: two unrelated texels are 2 apart on average
    penalty = 2.0 * params.coherence
    for lvl in range(top, -1, -1):
        f = levels[lvl]
        if lvl < top:
            smap = upsample(smap, *shape[lvl], f.shape[:2])
        kcoh = k_coherence(f, params.k, params.radius)
        order = raster(*shape[lvl])
        dirty = np.ones(shape[lvl], np.bool_)
        for it in range(params.passes):
            causal = lvl == top and it == 0
            refine_pixels(
                smap, f, kcoh, order, params.radius, params.tileable, causal, penalty, dirty
            )
            report(progress, (top - lvl) * params.passes + it + 1, total, f"level {lvl}")
    return smap, params
