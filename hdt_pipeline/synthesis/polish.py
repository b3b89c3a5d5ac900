"""The patch-coherence polish that ends the hybrid method: discrete texture optimization.

Quilting's cuts and the hybrid's pixel re-synthesis leave windows across the
seams that exist nowhere in the exemplar. The polish lowers Kwatra et al.'s
energy (the distance of every output window to its nearest exemplar window)
on the source map itself, in the discrete form of Han et al. (2006), so that
every texel stays an exemplar texel and every condition of the BTF stays
coherent. Each of ``iterations`` steps:

1. **search** (:func:`~._optimize_kernels.search`, PatchMatch): every window of
   side ``2 r + 1`` (:data:`RADIUS`) that holds a jump of the map (after the
   first step, only those over a texel the step before changed: the others
   would search again for what they found) looks for its nearest exemplar
   window, starting from its match of the step before (at first, from where
   the map says its centre came from);
2. **choose** (:func:`~._optimize_kernels.nearest_proposal`): every texel under
   a window whose match moved takes, of the exemplar texels the windows over
   it propose, the one nearest their mean.

A window inside one verbatim copy matches itself exactly and is not
searched, so the work follows the seams: in each step, a texel farther than
``2 r`` from every jump of the map keeps its source.

The steps choose texels by their windows alone and leave many small seams. A
last sweep (:func:`~._closing_kernels.close_seams`) then gives each texel at a
jump the continuation of one of its neighbours wherever that lowers the seam
cost of its four edges, held near the steps' choice by :data:`ANCHOR`.
Choosing by windows and seam costs at once (a count of the neighbours a choice
does not continue, or their seam costs, added to its distance) buys the seams
with more patch coherence than the sweep after the steps does (BENCHMARKS.md,
the eleventh #21 pass).

Deterministic: the steps are Jacobi steps, with random candidates from a
counter-based hash keyed by ``seed`` and the step; the closing sweep is
red-black.
"""

from __future__ import annotations

import numpy as np

from ._closing_kernels import close_seams
from ._optimize_kernels import nearest_proposal, search
from .features import principal_components
from .seams import grown, near_seams

#: Window radius: windows of (2 RADIUS + 1)^2 texels (on the tuning photographs 9 x 9
#: reached the same patch coherence with a higher seam error, 5 x 5 a worse coherence).
RADIUS = 3
#: Random candidates per window and search (PatchMatch's halving window).
SAMPLES = 4
#: Principal components of the features the windows are compared on (as many as the
#: patch coherence metric searches in, :data:`~.metrics.COHERENCE_DIMS`).
DIMS = 8
#: The closing sweep's weight of a texel's squared feature distance from the source the
#: steps chose (the features have unit energy: two unrelated texels are 2 apart). On the
#: six tuning photographs (seeds 0-1), against no weight, 2 lowers patch coherence by
#: 1-7 % (grass 0.0483 -> 0.0451) and raises the seam error by 5-13 %, which stays 22-88 %
#: below the peer's on each; 4 raises it 23-35 % for 0-3 % more coherence (BENCHMARKS.md).
ANCHOR = 2.0


def polish(
    feats: np.ndarray, smap: np.ndarray, iterations: int, wrap: bool, seed: int
) -> np.ndarray:
    """The source map after ``iterations`` steps of the polish and the closing sweep.

    Parameters
    ----------
    feats : (H, W, D) float32 exemplar features (the ones the method matched on)
    smap : (Ho, Wo, 2) int32 source map, every entry inside the exemplar
    iterations : int >= 0 (0 returns ``smap`` unchanged, with no closing sweep)
    wrap : bool, toroidal tile
    seed : int >= 0, keys the random candidates

    Returns
    -------
    (Ho, Wo, 2) int32, a new array.
    """
    h, w = feats.shape[:2]
    r = min(RADIUS, (min(h, w) - 1) // 2)
    smap = smap.copy()
    if r < 1:
        return smap
    k = feats.shape[2]
    if k > DIMS:
        feats = principal_components(feats.reshape(h * w, k), DIMS).reshape(h, w, -1)
    feats = np.ascontiguousarray(feats, np.float32)
    # no uniformity or nearby-reuse terms: one cell covers the tile, with no uses counted
    zero = np.zeros((h, w))
    unused = np.zeros((1, 1, h, w), np.float32)
    cell = max(smap.shape[:2])
    nnf = _centres(smap, (h, w), r)
    moved = None  # the texels the step before changed
    for it in range(iterations):
        windows = near_seams(smap, r, wrap)
        if moved is not None:
            windows &= grown(moved, r, wrap)
        # a window inside one copy matches itself; the others start from their last match
        # (in place: at 4096 x 4096 each of these maps is 134 MB)
        centres = _centres(smap, (h, w), r)
        inside = ~windows
        reset = inside & np.any(nnf != centres, axis=-1)
        nnf[inside] = centres[inside]
        del centres, inside
        key = seed * 64 + it
        new, _ = search(
            feats, smap, feats, nnf, zero, unused, cell, 0.0, r, wrap, key, SAMPLES, windows
        )
        # a texel chooses again where a window over it proposes anew
        voters = grown(np.any(new != nnf, axis=-1) | reset, r, wrap)
        nnf = new
        if not voters.any():
            break
        out = nearest_proposal(feats, nnf, smap, voters, r, wrap)
        moved = np.any(out != smap, axis=-1)
        smap = out
    return close_seams(feats, smap, wrap, ANCHOR) if iterations else smap


def _centres(smap: np.ndarray, shape: tuple[int, int], r: int) -> np.ndarray:
    """Each texel's window centred on its source, kept ``r`` inside an exemplar of
    ``shape``: (Ho, Wo, 2) int32 (the exact match of a window inside one verbatim copy)."""
    return np.clip(smap, np.int32(r), np.array(shape, np.int32) - np.int32(1 + r))
