"""The automatic repetition remedy of quilting and hybrid (``reuse`` left unset, the default).

Plain Efros-Freeman placement on a small exemplar keeps choosing the same few
continuations, and the tile repeats distinctive exemplar regions close
together (:mod:`.repetition`); the reuse cost and staggered rows of
:mod:`.quilt` remove that repetition but break the cells of a periodic
texture (a woven lattice, a printed pattern). The rule, per exemplar and tile:

1. **a lattice keeps the plain placement.** The exemplar is a lattice when its
   autocorrelation (leading feature, lags up to half the exemplar) has strong
   peaks, at least :data:`LATTICE`, in two directions at least
   :data:`LATTICE_ANGLE` degrees apart (:func:`lattice_strength`): copies
   repeated at its periods are the texture's own regularity, and the plain
   overlap search continues its cells.
2. **otherwise the plain patch map is measured**: when its visible repetition
   (:func:`~.repetition.visible_repetition` on the features' distinctive
   blocks) is above :data:`TARGET`, the patches are placed again
   with the reuse cost of each rung of :data:`LADDER` (with staggered rows)
   in turn, and the first map that is not visibly repetitive is kept (the
   last rung's if none): the lightest cost that removes the repetition, since
   every rung costs patch coherence. Each map is measured as the method
   returns it (the hybrid's after its seam re-synthesis, which breaks some
   copies: the quilted map alone overstates its repetition), but for a
   quilted map too repetitive for the re-synthesis to save
   (:data:`FINISH_REACH`), which is rejected before it.

Everything is deterministic: the rungs reuse the tile's seed, the measure
has no randomness.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from .metrics import autocorrelation
from .prefetcher import Prefetcher
from .repetition import DESCRIPTOR_STRIDE, distinctive_blocks, visible_repetition

if TYPE_CHECKING:
    from .params import SynthesisParams

#: Autocorrelation both lattice directions reach for the exemplar to count as a lattice:
#: chosen on the procedural BTF materials and the tuning photographs (towel 0.59, weave
#: 0.91, brick 0.72 are lattices; reptile skin 0.45, text 0.36, nuts 0.00 are not).
LATTICE = 0.5
#: Two peak directions at least this many degrees apart span a lattice.
LATTICE_ANGLE = 30.0
#: Visible repetition a remedied map must get below: :data:`~.repetition.VISIBLE` (0.22) less
#: a margin for the features' distinctive blocks differing from those of the colour values
#: the benchmark scores (on the tuning photographs' hybrid maps the two scores agree to
#: 0.001). 0.15 before the maps were measured after the hybrid's re-synthesis: it pushed
#: text to the 0.3 rung, which breaks its lines of letters (BENCHMARKS.md, fourth pass).
TARGET = 0.2
#: A quilted map whose visible repetition is above this many times :data:`TARGET` is
#: rejected without the hybrid's seam re-synthesis: on the tuning photographs' maps above
#: :data:`TARGET` the re-synthesis left at least 0.51 of the score (grass, tileable: 0.305
#: -> 0.156), and the maps it brought below were at most 1.53 times the target before it
#: (BENCHMARKS.md). An empirical bound: a map just above it could, in principle, have been
#: saved, and then a heavier rung is taken.
FINISH_REACH = 2.0
#: Reuse costs tried in turn (each with staggered rows) on a visibly repetitive plain map.
LADDER = (0.1, 0.2, 0.3)
#: The distinctive blocks are described on at most about this many grid points per side.
MAX_DESCRIPTOR_GRID = 64


def off_centre_autocorrelation(feats: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The leading feature's autocorrelation and the lags outside its central peak.

    Parameters
    ----------
    feats : (H, W, K) float features

    Returns
    -------
    ac : (2 L + 1, 2 L + 1) float64, normalised autocorrelation for lags in
        ``[-L, L]^2``, ``L = min(H, W) // 2`` (:func:`~.metrics.autocorrelation`)
    away : same shape, bool: outside the central peak (the connected region of
        positive values around lag 0, 4-connected); every positive lag when the
        value at lag 0 is not positive (a constant feature)
    """
    h, w = feats.shape[:2]
    lag = max(1, min(h, w) // 2)
    ac = autocorrelation(feats[:, :, :1], lag, wrap=False)[0]
    positive = ac > 0
    if not positive[lag, lag]:
        return ac, positive
    return ac, ~connected_region(positive, (lag, lag))


def _run_ids(mask: np.ndarray) -> np.ndarray:
    """(H, W) int64: an id per run of True values along each row (runs numbered from 1).

    Entries where ``mask`` is False hold the id of the run before them: read them only
    through ``mask``.
    """
    starts = mask.copy()
    starts[:, 1:] &= ~mask[:, :-1]
    return np.cumsum(starts.ravel()).reshape(mask.shape)


def connected_region(mask: np.ndarray, seed: tuple[int, int]) -> np.ndarray:
    """The 4-connected region of True values of ``mask`` (H, W) holding ``seed``: (H, W) bool.

    Grown a whole run at a time, along rows then columns, until it stops growing
    (as many rounds as the region's paths turn corners, not as its texels).
    ``mask[seed]`` must be True.
    """
    rows, cols = _run_ids(mask), _run_ids(mask.T).T
    region = np.zeros_like(mask)
    region[seed] = True
    size = 0
    while int(region.sum()) > size:
        size = int(region.sum())
        for ids in (rows, cols):
            reached = np.zeros(int(ids.max()) + 1, bool)
            reached[ids[region]] = True
            region = mask & reached[ids]
    return region


def lattice_strength(feats: np.ndarray) -> float:
    """The weaker of the two strongest autocorrelation peaks in independent directions.

    The first peak is the highest autocorrelation outside the central peak
    (:func:`off_centre_autocorrelation`); the second the highest at a lag whose
    direction is at least :data:`LATTICE_ANGLE` from the first's (up to sign).
    Near 1 for a texture repeating a cell on a 2D lattice (or a stripe pattern,
    constant along its stripes), low for a stochastic texture; 0 when there is
    no second direction.
    """
    ac, away = off_centre_autocorrelation(feats)
    if not away.any():
        return 0.0
    lag = ac.shape[0] // 2
    dy, dx = np.mgrid[-lag : lag + 1, -lag : lag + 1].astype(np.float64)
    first = int(np.argmax(np.where(away, ac, -np.inf)))
    fy, fx = dy.flat[first], dx.flat[first]
    cos = np.abs(dy * fy + dx * fx) / np.maximum(np.hypot(dy, dx) * math.hypot(fy, fx), 1e-12)
    other = away & (cos < math.cos(math.radians(LATTICE_ANGLE)))
    if not other.any():
        return 0.0
    return float(min(ac.flat[first], ac[other].max()))


def descriptor_stride(shape: tuple[int, int]) -> int:
    """Grid stride of the distinctive blocks: :data:`~.repetition.DESCRIPTOR_STRIDE`, larger
    on exemplars over ``2 x MAX_DESCRIPTOR_GRID`` texels a side (bounds the quadratic search)."""
    return max(DESCRIPTOR_STRIDE, math.ceil(max(shape) / MAX_DESCRIPTOR_GRID))


def remedied(
    feats: np.ndarray, params: SynthesisParams, place, finish=None, progress=None, distinct=None
):
    """Patches placed by ``place`` with the reuse cost chosen by the module's rule.

    Parameters
    ----------
    feats : (H, W, K) float32 normalised features
    params : the tile's parameters; ``params.reuse`` None (the rule decides)
    place : ``(feats, params, progress) -> (source_map, overlap_error)``, the
        placement of :func:`~.quilt.place_patches` with an explicit ``reuse``
        (on a worker thread too, :class:`~.prefetcher.Prefetcher`: the next
        rung's map is placed while the one before is judged, the same bytes)
    finish : ``(source_map, overlap_error, params) -> None`` completing a placed map
        in place (the hybrid's seam re-synthesis), or None. Each map is judged
        finished, but a map more than :data:`FINISH_REACH` times :data:`TARGET`
        repetitive before it is rejected unfinished (on the tuning photographs the
        finish never brought such a map below the target)
    distinct : (H, W) bool, the features' distinctive blocks as the rule finds them
        (:func:`~.repetition.distinctive_blocks` at :func:`descriptor_stride`), or None
        to find them here

    Returns
    -------
    source_map, overlap_error : the chosen map (finished) and its overlap error
    reuse : float, the cost chosen (0.0: the plain placement)
    """
    tried = dataclasses.replace(params, reuse=0.0)
    smap, over = place(feats, tried, progress)
    if lattice_strength(feats) >= LATTICE:
        if finish is not None:
            finish(smap, over, tried)
        return smap, over, 0.0
    rungs = [dataclasses.replace(params, reuse=r, jitter=True) for r in LADDER]
    # each rung's map is placed on a worker thread while the map before it is judged
    with Prefetcher() as ahead:
        ahead.start_reporting(place, feats, rungs[0], progress=progress)
        if distinct is None:
            distinct = distinctive_blocks(feats, descriptor_stride(feats.shape[:2]))
        for i, rung in enumerate(rungs):
            score = visible_repetition(smap, distinct, params.tileable).score
            if finish is not None and score <= FINISH_REACH * TARGET:
                finish(smap, over, tried)
                score = visible_repetition(smap, distinct, params.tileable).score
            if score <= TARGET:
                return smap, over, tried.reuse
            tried = rung
            smap, over = ahead.result()
            if i + 1 < len(rungs):
                ahead.start_reporting(place, feats, rungs[i + 1], progress=progress)
    if finish is not None:
        finish(smap, over, tried)
    return smap, over, tried.reuse
