"""Quality of a synthesized tile, measured on the BTF itself (0 = perfect).

The first three metrics look at texel *values* under many conditions, not at the
features synthesis matched on, so that they judge what a renderer will show.
:func:`score` reads a seeded random sample of at most ``conditions`` conditions
of the store (all of them when the store has fewer) and stacks their channels
into one vector per texel, ``V`` (H, W, D = conditions x channels). Distances
are normalised by ``2 E``, where ``E`` is the mean squared deviation of the
exemplar's vectors from their mean: two unrelated texels are 1 apart on average.

(a) ``patch_coherence``: for a seeded sample of non-overlapping output patches
    (8 x 8), the squared distance to the nearest exemplar patch (exact search),
    per texel. For speed the vectors are first projected onto their 8 leading
    principal components (the fraction of variance they hold is reported).
(b) ``seam_error``: the mean over all texel edges (the wrap-around edges too
    when tileable) of the cost of discontinuities of the source map: across an
    edge where the map jumps, how far the texel there is from the one the
    exemplar would have put there (see :func:`~._kernels.seam_costs`).
(c) ``structure``: the distance between the normalised autocorrelations of
    the exemplar and of the tile for lags up to half the smaller side (mean
    absolute difference, channels weighted by variance, lags by how many
    exemplar texel pairs their estimate rests on). It sees macro
    patterns: a tile that lost them decorrelates too fast.
(d) ``repetition``: the fraction of tile texels that lie in a verbatim copy
    of the exemplar larger than :data:`REPETITION_AREA` of its area (a
    coherent region: texels joined by edges across which the source map is
    continuous, see :func:`coherent_regions`). (a)-(c) all reward copying the
    exemplar whole; this one does not: 0 = no large verbatim copies, 1 = the
    tile is nothing but such copies. It looks at the source map only.
"""

from __future__ import annotations

import numpy as np
from scipy import fft
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..store import Store, read_conditions
from ..tiles import gather
from ..tiles import texel_vectors as tile_vectors
from ._kernels import nearest_patch_ssd, seam_costs
from .features import pca_basis

#: Side of the patches patch coherence compares.
COHERENCE_PATCH = 8
#: How many output patches patch coherence samples (seeded).
COHERENCE_SAMPLES = 256
#: Principal components the patch search runs in.
COHERENCE_DIMS = 8
#: Seed of every sample the metrics draw (independent of the synthesis seed).
METRIC_SEED = 0
#: A coherent region larger than this fraction of the exemplar's area is a verbatim copy.
REPETITION_AREA = 0.25


def sample_conditions(n: int, count: int, seed: int = METRIC_SEED) -> np.ndarray:
    """Sorted seeded sample of ``min(n, count)`` condition indices: (m,) int64."""
    if n <= count:
        return np.arange(n, dtype=np.int64)
    return np.sort(np.random.default_rng(seed).choice(n, size=count, replace=False))


def texel_vectors(texels: np.ndarray) -> np.ndarray:
    """(n, H, W, C) conditions -> (H, W, n*C) float32 vectors, one per texel."""
    h, w = texels.shape[1:3]
    return tile_vectors(texels).reshape(h, w, -1)


def _energy(vals: np.ndarray) -> float:
    flat = vals.reshape(-1, vals.shape[-1]).astype(np.float64)
    e = float(np.mean(np.sum((flat - flat.mean(axis=0)) ** 2, axis=1)))
    return e if e > 0 else 1.0


def patch_coherence(
    exemplar: np.ndarray, tile: np.ndarray, smap: np.ndarray | None = None
) -> tuple[float, float]:
    """Metric (a): mean nearest-patch distance of sampled tile patches.

    Parameters
    ----------
    exemplar : (H, W, D) float32 texel vectors
    tile : (Ho, Wo, D) float32 texel vectors of the tile
    smap : (Ho, Wo, 2) int32 or None; where given, each search starts at the
        patch the map names (faster, same result)

    Returns
    -------
    value : float, 0 when every sampled patch exists in the exemplar
    variance_kept : float in [0, 1], fraction of the vectors' variance the projection
        keeps (:func:`~.features.pca_basis`)
    """
    p = COHERENCE_PATCH
    h, w, d = exemplar.shape
    flat = exemplar.reshape(-1, d).astype(np.float64)
    mean, axes, kept = pca_basis(flat, COHERENCE_DIMS)
    proj_ex = ((flat - mean) @ axes).astype(np.float32).reshape(h, w, -1)
    ho, wo = tile.shape[:2]
    ys, xs = np.meshgrid(np.arange(0, ho - p + 1, p), np.arange(0, wo - p + 1, p), indexing="ij")
    corners = np.stack([ys.ravel(), xs.ravel()], axis=1)
    rng = np.random.default_rng(METRIC_SEED)
    if corners.shape[0] > COHERENCE_SAMPLES:
        pick = np.sort(rng.choice(corners.shape[0], COHERENCE_SAMPLES, replace=False))
        corners = corners[pick]
    offs = np.arange(p)
    rr = corners[:, 0, None, None] + offs[None, :, None]
    cc = corners[:, 1, None, None] + offs[None, None, :]
    queries = ((tile[rr, cc].astype(np.float64) - mean) @ axes).astype(np.float32)
    start = np.zeros((corners.shape[0], 2), np.int64)
    if smap is not None:
        start = smap[corners[:, 0], corners[:, 1]].astype(np.int64)
    ssd = nearest_patch_ssd(proj_ex, np.ascontiguousarray(queries), start)
    value = float(np.mean(ssd)) / (p * p * 2.0 * _energy(proj_ex))
    return value, kept


def seam_map(exemplar: np.ndarray, smap: np.ndarray, wrap: bool) -> tuple[np.ndarray, np.ndarray]:
    """Normalised cost of every right / down edge: (2, Ho, Wo) float64 and its validity mask."""
    cost, valid = seam_costs(np.ascontiguousarray(exemplar, np.float32), smap, wrap)
    return cost / (2.0 * _energy(exemplar)), valid


def seam_error(exemplar: np.ndarray, smap: np.ndarray, wrap: bool) -> float:
    """Metric (b): mean normalised seam cost over all edges (wrap edges when ``wrap``)."""
    cost, valid = seam_map(exemplar, smap, wrap)
    return float(cost[valid].mean()) if valid.any() else 0.0


def seam_profile(exemplar: np.ndarray, smap: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean normalised seam cost of each column and row boundary, wrap included.

    Returns
    -------
    columns : (Wo,) float64, ``columns[x]`` = mean cost of the edges between
        column x and x + 1; the last entry is the wrap-around boundary
    rows : (Ho,) float64, the same for row boundaries
    """
    cost, _ = seam_map(exemplar, smap, wrap=True)
    return cost[0].mean(axis=0), cost[1].mean(axis=1)


def autocorrelation(vals: np.ndarray, max_lag: int, wrap: bool) -> np.ndarray:
    """Normalised autocorrelation for lags in [-max_lag, max_lag]^2.

    Parameters
    ----------
    vals : (h, w, D) float
    wrap : circular (a tileable tile) or zero-padded with per-lag overlap counts

    Returns
    -------
    (D, 2 max_lag + 1, 2 max_lag + 1) float64, 1 at lag 0 (0 for constant channels).
    """
    h, w, _ = vals.shape
    x = np.moveaxis(vals.astype(np.float64), 2, 0)
    x = x - x.mean(axis=(1, 2), keepdims=True)
    size = (h, w) if wrap else (h + max_lag, w + max_lag)
    spec = fft.rfft2(x, s=size)
    ac = fft.irfft2(spec * np.conj(spec), s=size)
    lags = np.arange(-max_lag, max_lag + 1)
    ac = ac[:, lags[:, None] % size[0], lags[None, :] % size[1]]
    if wrap:
        counts = np.full((lags.size, lags.size), float(h * w))
    else:
        counts = (h - np.abs(lags))[:, None] * (w - np.abs(lags))[None, :].astype(np.float64)
    ac = ac / counts
    zero = ac[:, max_lag, max_lag][:, None, None]
    return np.divide(ac, zero, out=np.zeros_like(ac), where=zero > 0)


def structure_distance(exemplar: np.ndarray, tile: np.ndarray, wrap: bool) -> float:
    """Metric (c): weighted mean |autocorrelation difference| over channels and lags.

    Channels weigh by their variance in the exemplar, lags by the number of
    exemplar texel pairs behind the exemplar's estimate (large lags rest on few).
    """
    h, w = exemplar.shape[:2]
    lag = max(1, min(h, w, *tile.shape[:2]) // 2)
    a_ex = autocorrelation(exemplar, lag, wrap=False)
    a_tile = autocorrelation(tile, lag, wrap=wrap)
    lags = np.abs(np.arange(-lag, lag + 1))
    pairs = (h - lags)[:, None] * (w - lags)[None, :].astype(np.float64)
    var = np.var(exemplar.reshape(-1, exemplar.shape[-1]).astype(np.float64), axis=0)
    weight = var / var.sum() if var.sum() > 0 else np.full(var.shape, 1.0 / var.size)
    per_channel = np.sum(np.abs(a_tile - a_ex) * pairs, axis=(1, 2)) / pairs.sum()
    return float(np.sum(weight * per_channel))


def edge_continuity(smap: np.ndarray, wrap: bool) -> tuple[np.ndarray, np.ndarray]:
    """Which right / down edges of a source map are continuous, and which exist.

    The edge from output texel p to q = p + e is continuous when
    ``S(q) = S(p) + e``: the exemplar has the two texels side by side too.

    Returns
    -------
    continuous : (2, Ho, Wo) bool, [0] right edges, [1] down edges
    valid : (2, Ho, Wo) bool, edges that exist (the last column/row only when ``wrap``)
    """
    s = smap.astype(np.int64)
    cont = np.zeros((2, *s.shape[:2]), bool)
    valid = np.ones_like(cont)
    for e, axis in enumerate((1, 0)):
        step = np.zeros(2, np.int64)
        step[axis] = 1
        cont[e] = np.all(np.roll(s, -1, axis=axis) == s + step, axis=-1)
        if not wrap:
            valid[e][(slice(None),) * axis + (-1,)] = False
    return cont & valid, valid


def coherent_regions(smap: np.ndarray, wrap: bool) -> np.ndarray:
    """Label the verbatim copies of a source map: (Ho, Wo) int, one label per region.

    Two 4-neighbours are in the same region when the edge between them is
    continuous (:func:`edge_continuity`, across the wrap when ``wrap``).
    """
    ho, wo = smap.shape[:2]
    cont, _ = edge_continuity(smap, wrap)
    ids = np.arange(ho * wo).reshape(ho, wo)
    src = np.concatenate([ids[cont[0]], ids[cont[1]]])
    dst = np.concatenate([np.roll(ids, -1, axis=1)[cont[0]], np.roll(ids, -1, axis=0)[cont[1]]])
    graph = coo_matrix((np.ones(src.size, np.int8), (src, dst)), shape=(ho * wo, ho * wo))
    return connected_components(graph, directed=False)[1].reshape(ho, wo)


def repetition(smap: np.ndarray, exemplar: tuple[int, int], wrap: bool) -> float:
    """Metric (d): fraction of texels in coherent regions above ``REPETITION_AREA`` of ``H x W``."""
    labels = coherent_regions(smap, wrap)
    area = np.bincount(labels.ravel())
    big = area > REPETITION_AREA * exemplar[0] * exemplar[1]
    return float(np.mean(big[labels]))


def score_vectors(
    exemplar: np.ndarray, smap: np.ndarray, wrap: bool, tile: np.ndarray | None = None
) -> dict:
    """All three metrics of a source map over texel vectors.

    Parameters
    ----------
    exemplar : (H, W, D) float32
    smap : (Ho, Wo, 2) int32
    wrap : the tile is tileable (wrap-around edges count; circular autocorrelation)
    tile : (Ho, Wo, D) float32 or None; the tile's vectors if they are not
        exactly ``exemplar[smap]`` (e.g. another synthesizer's image)

    Returns
    -------
    dict : patch_coherence, seam_error, structure, repetition (floats, 0 = perfect)
    and coherence_variance_kept.
    """
    if tile is None:
        tile = gather(exemplar, smap)
        start = smap
    else:
        start = None
    coh, kept = patch_coherence(exemplar, tile, start)
    return {
        "patch_coherence": coh,
        "seam_error": seam_error(exemplar, smap, wrap),
        "structure": structure_distance(exemplar, tile, wrap),
        "repetition": repetition(smap, exemplar.shape[:2], wrap),
        "coherence_variance_kept": kept,
    }


def score(store: Store, smap: np.ndarray, wrap: bool, conditions: int = 32) -> dict:
    """The metrics of a source map on a store's BTF (module docstring).

    Parameters
    ----------
    store : the opened store (its texels are the exemplar)
    smap : (Ho, Wo, 2) int32
    wrap : the tile is tileable
    conditions : at most this many conditions are read (seeded random sample)

    Returns
    -------
    dict : the metrics plus ``conditions_scored``.
    """
    idx = sample_conditions(store.n, conditions)
    vals = texel_vectors(read_conditions(store, idx))
    return {**score_vectors(vals, smap, wrap), "conditions_scored": int(idx.size)}
