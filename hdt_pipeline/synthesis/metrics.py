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

Two ways to score (``hdt synthesize --metrics sample|full``):

``full`` (:func:`score`, the benchmarks)
    (a)-(d) as above on ``conditions`` conditions (32 by default), every
    texel of the tile. ``hdt synthesize`` computes them block by block of
    conditions on the compute engine (:mod:`.metrics_blocks`): the same
    numbers to rounding, past 128 dimensions with a randomized PCA for (a).
``sample`` (:func:`score` with ``sample=True``, the default of ``hdt synthesize``)
    the same metrics estimated from a seeded sample: :data:`SAMPLE_CONDITIONS`
    conditions, :data:`SAMPLE_PATCHES` patches for (a), and for (c) the
    tile's autocorrelation from :data:`SAMPLE_WINDOWS` windows of
    :data:`WINDOW_LAGS` x the largest lag a side (the whole tile when it is no
    larger); (b) and (d) still see every edge. Its cost hardly grows with the
    tile (measured in ``hdt bench cli``: BENCHMARKS.md).

Memory: no array of the tile's texel vectors is ever formed. Patch queries and
seams read the exemplar through the source map; the autocorrelation of (c)
runs over the channels in groups of at most :data:`CHUNK_BYTES` of FFT work
arrays; (d) labels texels in one int32 array. The working set is therefore the
source map (8 bytes a texel), one int32 and two bool arrays of the tile's size
((d), the continuity of its edges) and a few FFT arrays of one channel:
about 60 bytes a texel plus the exemplar's vectors, whatever the number of
conditions.
"""

from __future__ import annotations

import numpy as np

from ..store import Store, read_conditions
from ..threads import on_one_blas_thread
from ..tiles import gather
from ..tiles import texel_vectors as tile_vectors
from ._kernels import coherent_labels, continuity, nearest_patch_ssd, seam_costs, seam_sums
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
#: Conditions a sampled score reads (seeded; all when the store has fewer).
SAMPLE_CONDITIONS = 2
#: Output patches a sampled score's patch coherence searches.
SAMPLE_PATCHES = 32
#: Windows of the tile a sampled score's structure reads, and their side in largest lags.
SAMPLE_WINDOWS = 2
WINDOW_LAGS = 3
#: Bytes of FFT work arrays the structure metric holds at once (channels are grouped to fit).
CHUNK_BYTES = 256 * 2**20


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


@on_one_blas_thread
def patch_coherence(
    exemplar: np.ndarray,
    tile: np.ndarray | None,
    smap: np.ndarray | None = None,
    samples: int = COHERENCE_SAMPLES,
) -> tuple[float, float]:
    """Metric (a): mean nearest-patch distance of sampled tile patches.

    Parameters
    ----------
    exemplar : (H, W, D) float32 texel vectors
    tile : (Ho, Wo, D) float32 texel vectors of the tile, or None when it is
        exactly ``exemplar[smap]`` (then only the sampled patches are gathered)
    smap : (Ho, Wo, 2) int32 or None; where given, each search starts at the
        patch the map names (faster, same result); required when ``tile`` is None
    samples : how many non-overlapping patches are sampled (seeded)

    Returns
    -------
    value : float, 0 when every sampled patch exists in the exemplar
    variance_kept : float in [0, 1], fraction of the vectors' variance the projection
        keeps (:func:`~.features.pca_basis`)
    """
    h, w, d = exemplar.shape
    flat = exemplar.reshape(-1, d).astype(np.float64)
    mean, axes, kept = pca_basis(flat, COHERENCE_DIMS)
    proj_ex = ((flat - mean) @ axes).astype(np.float32).reshape(h, w, -1)
    corners, rr, cc = _patch_grid((tile if tile is not None else smap).shape[:2], samples)
    if tile is None:
        patches = gather(exemplar, smap[rr, cc])
    else:
        patches = tile[rr, cc]
    queries = ((patches.astype(np.float64) - mean) @ axes).astype(np.float32)
    return _nearest_patch_value(proj_ex, queries, corners, smap), kept


def _patch_grid(shape: tuple[int, int], samples: int) -> tuple[np.ndarray, ...]:
    """The sampled non-overlapping patches of a tile of ``shape``.

    Returns
    -------
    corners : (m, 2) int64 top-left corners, m <= ``samples`` (seeded, raster order)
    rr, cc : (m, P, 1) and (m, 1, P) int64 indices of their texels (P = COHERENCE_PATCH)
    """
    p = COHERENCE_PATCH
    ho, wo = shape
    ys, xs = np.meshgrid(np.arange(0, ho - p + 1, p), np.arange(0, wo - p + 1, p), indexing="ij")
    corners = np.stack([ys.ravel(), xs.ravel()], axis=1)
    rng = np.random.default_rng(METRIC_SEED)
    if corners.shape[0] > samples:
        pick = np.sort(rng.choice(corners.shape[0], samples, replace=False))
        corners = corners[pick]
    offs = np.arange(p)
    rr = corners[:, 0, None, None] + offs[None, :, None]
    cc = corners[:, 1, None, None] + offs[None, None, :]
    return corners, rr, cc


def _nearest_patch_value(
    proj_ex: np.ndarray, queries: np.ndarray, corners: np.ndarray, smap: np.ndarray | None
) -> float:
    """Mean nearest-patch SSD of projected query patches, normalised (metric (a)).

    proj_ex : (H, W, k) float32 projected exemplar; queries : (m, P, P, k) float32;
    smap, where given, names where each patch's corners came from (the search's first guesses).
    """
    p = COHERENCE_PATCH
    start = np.zeros((corners.shape[0], 1, 2), np.int64)
    if smap is not None:
        start = _patch_sources(smap, corners)
    queries = np.ascontiguousarray(queries)
    ssd = nearest_patch_ssd(proj_ex, queries, start, *block_means(proj_ex, queries))
    return float(np.mean(ssd)) / (p * p * 2.0 * _energy(proj_ex))


def block_means(exemplar: np.ndarray, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The block means :func:`~._kernels.nearest_patch_ssd` bounds its search with.

    exemplar : (H, W, D) float32; queries : (n, P, P, D) float32. Returns the mean of
    every exemplar block of side ``P // 2`` (:func:`patch_means`) and (n, 2, 2, D)
    float64 the means of each query's four blocks at offsets 0 and ``P // 2``.
    """
    half = queries.shape[1] // 2
    q = queries.astype(np.float64)
    q_means = np.empty((q.shape[0], 2, 2, q.shape[-1]))
    for a in range(2):
        for b in range(2):
            block = q[:, a * half : (a + 1) * half, b * half : (b + 1) * half]
            q_means[:, a, b] = block.mean(axis=(1, 2))
    return patch_means(exemplar, half), q_means


def patch_means(vals: np.ndarray, p: int) -> np.ndarray:
    """Mean of every p x p patch of ``vals`` (H, W, D): (H - p + 1, W - p + 1, D) float64
    (box sums from one summed-area table)."""
    sat = np.zeros((vals.shape[0] + 1, vals.shape[1] + 1, vals.shape[2]))
    np.cumsum(np.cumsum(vals, axis=0, dtype=np.float64), axis=1, out=sat[1:, 1:])
    box = sat[p:, p:] - sat[:-p, p:] - sat[p:, :-p] + sat[:-p, :-p]
    return box / (p * p)


def _patch_sources(smap: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Where the source map says each patch's four corner texels came from, as the
    patch's own top-left corner: (m, 4, 2) int64 (the search's first guesses)."""
    last = COHERENCE_PATCH - 1
    offs = np.array([[0, 0], [0, last], [last, 0], [last, last]], np.int64)
    at = corners[:, None, :] + offs[None]
    return smap[at[..., 0], at[..., 1]].astype(np.int64) - offs[None]


def projected_coherence(proj_ex: np.ndarray, smap: np.ndarray, samples: int) -> float:
    """Metric (a) from an exemplar already projected on its principal axes.

    The tile is ``exemplar[smap]``, so its patches' projections are gathered
    from ``proj_ex`` (H, W, k) float32; ``smap`` (Ho, Wo, 2) int32.
    """
    corners, rr, cc = _patch_grid(smap.shape[:2], samples)
    queries = gather(proj_ex, smap[rr, cc])
    return _nearest_patch_value(proj_ex, queries, corners, smap)


def seam_map(exemplar: np.ndarray, smap: np.ndarray, wrap: bool) -> tuple[np.ndarray, np.ndarray]:
    """Normalised cost of every right / down edge: (2, Ho, Wo) float64 and its validity mask."""
    cost, valid = seam_costs(np.ascontiguousarray(exemplar, np.float32), smap, wrap)
    return cost / (2.0 * _energy(exemplar)), valid


def seam_error(exemplar: np.ndarray, smap: np.ndarray, wrap: bool) -> float:
    """Metric (b): mean normalised seam cost over all edges (wrap edges when ``wrap``).

    Summed row by row (:func:`~._kernels.seam_sums`): no per-edge array is formed.
    """
    total, count = seam_sums(np.ascontiguousarray(exemplar, np.float32), smap, wrap)
    n = int(count.sum())
    return float(total.sum()) / (n * 2.0 * _energy(exemplar)) if n else 0.0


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


def _lag_sums(x: np.ndarray, max_lag: int, wrap: bool) -> tuple[np.ndarray, np.ndarray]:
    """Sums of products of centred values at each lag, and how many pairs each holds.

    Parameters
    ----------
    x : (D, h, w) or (n, D, h, w) float64, already centred; with n windows the
        sums and counts are over all of them (their power spectra added before
        the one inverse transform)
    wrap : circular or zero-padded

    Returns
    -------
    sums : (D, 2 max_lag + 1, 2 max_lag + 1) float64
    counts : (2 max_lag + 1, 2 max_lag + 1) float64
    """
    h, w = x.shape[-2:]
    size = (h, w) if wrap else (h + max_lag, w + max_lag)
    spec = np.fft.rfft2(x, s=size)
    power = spec * np.conj(spec)
    if x.ndim == 4:
        power = power.sum(axis=0)
    # the unscaled inverse times 1 / size: scipy.fft.irfft2's bits, without importing SciPy
    ac = np.fft.irfft2(power, s=size, norm="forward") * (1.0 / (size[0] * size[1]))
    lags = np.arange(-max_lag, max_lag + 1)
    sums = ac[:, lags[:, None] % size[0], lags[None, :] % size[1]]
    if wrap:
        counts = np.full((lags.size, lags.size), float(h * w))
    else:
        counts = (h - np.abs(lags))[:, None] * (w - np.abs(lags))[None, :].astype(np.float64)
    return sums, counts * (x.shape[0] if x.ndim == 4 else 1)


def _normalised(sums: np.ndarray, counts: np.ndarray, max_lag: int) -> np.ndarray:
    ac = sums / counts
    zero = ac[:, max_lag, max_lag][:, None, None]
    return np.divide(ac, zero, out=np.zeros_like(ac), where=zero > 0)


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
    x = np.moveaxis(vals.astype(np.float64), 2, 0)
    x = x - x.mean(axis=(1, 2), keepdims=True)
    return _normalised(*_lag_sums(x, max_lag, wrap), max_lag)


def windows(
    shape: tuple[int, int], side: int, count: int, wrap: bool, seed: int = METRIC_SEED
) -> np.ndarray | None:
    """Top-left corners of ``count`` seeded windows of ``side`` x ``side`` texels of a tile.

    Returns
    -------
    (count, 2) int64 corners (past the tile's edge across the wrap when ``wrap``),
    or None when the tile is no larger than a window on either side (read it whole).
    """
    ho, wo = shape
    if ho <= side and wo <= side:
        return None
    rng = np.random.default_rng(seed)
    hy, hx = (ho, wo) if wrap else (max(1, ho - side + 1), max(1, wo - side + 1))
    return np.stack([rng.integers(0, hy, count), rng.integers(0, hx, count)], axis=1)


def _tile_autocorrelation(
    exemplar: np.ndarray,
    smap: np.ndarray,
    tile: np.ndarray | None,
    lag: int,
    wrap: bool,
    corners: np.ndarray | None,
) -> np.ndarray:
    """The tile's normalised autocorrelation, channels in groups of at most CHUNK_BYTES.

    ``corners`` (:func:`windows`) None: the whole tile, exactly as
    :func:`autocorrelation`. Otherwise the estimate from those windows: products
    summed over all windows (zero-padded each) around the mean of their texels.
    """
    ho, wo = smap.shape[:2]
    d = exemplar.shape[-1]
    if corners is None:
        side_y, side_x = ho, wo
    else:
        side_y, side_x = min(ho, WINDOW_LAGS * lag), min(wo, WINDOW_LAGS * lag)
    area = (side_y + lag) * (side_x + lag) * (1 if corners is None else len(corners))
    group = max(1, CHUNK_BYTES // (5 * 8 * area))
    out = []
    for c0 in range(0, d, group):
        ch = slice(c0, min(d, c0 + group))
        src = exemplar[..., ch] if tile is None else tile[..., ch]
        if corners is None:
            part = src[smap[..., 0], smap[..., 1]] if tile is None else src
            out.append(autocorrelation(part, lag, wrap))
            continue
        ys = (corners[:, 0, None] + np.arange(side_y)[None, :]) % ho
        xs = (corners[:, 1, None] + np.arange(side_x)[None, :]) % wo
        if tile is None:
            cells = smap[ys[:, :, None], xs[:, None, :]]
            win = src[cells[..., 0], cells[..., 1]]
        else:
            win = src[ys[:, :, None], xs[:, None, :]]
        x = np.moveaxis(win.astype(np.float64), 3, 1)  # (windows, D, sy, sx)
        x = x - x.mean(axis=(0, 2, 3), keepdims=True)
        out.append(_normalised(*_lag_sums(x, lag, wrap=False), lag))
    return np.concatenate(out, axis=0)


def structure_distance(
    exemplar: np.ndarray,
    tile: np.ndarray | None,
    wrap: bool,
    smap: np.ndarray | None = None,
    corners: np.ndarray | None = None,
    reference: np.ndarray | None = None,
) -> float:
    """Metric (c): weighted mean |autocorrelation difference| over channels and lags.

    Channels weigh by their variance in the exemplar, lags by the number of
    exemplar texel pairs behind the exemplar's estimate (large lags rest on few).

    Parameters
    ----------
    exemplar : (H, W, D) float32 texel vectors
    tile : (Ho, Wo, D) float texel vectors of the tile, or None: ``exemplar[smap]``
        (gathered a group of channels at a time)
    smap : (Ho, Wo, 2) int32, required when ``tile`` is None
    corners : windows to estimate the tile's autocorrelation from
        (:func:`windows`); None: the whole tile
    reference : (H2, W2, D) float or None: values whose autocorrelation the tile's is
        compared with in place of the exemplar's, over the same lags with the same
        weights (the whole photograph an exemplar was cropped from, whose estimate
        rests on more texel pairs); H2, W2 >= the largest lag + 1
    """
    var, per_channel = structure_terms(exemplar, tile, wrap, smap, corners, reference)
    weight = var / var.sum() if var.sum() > 0 else np.full(var.shape, 1.0 / var.size)
    return float(np.sum(weight * per_channel))


def structure_terms(
    exemplar: np.ndarray,
    tile: np.ndarray | None,
    wrap: bool,
    smap: np.ndarray | None = None,
    corners: np.ndarray | None = None,
    reference: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Metric (c) per channel (arguments of :func:`structure_distance`).

    Returns
    -------
    var : (D,) float64, each channel's variance in the exemplar (its weight)
    per_channel : (D,) float64, its lag-weighted mean |autocorrelation difference|;
        channels in groups of at most :data:`CHUNK_BYTES` of FFT work arrays
    """
    h, w = exemplar.shape[:2]
    shape = (tile if tile is not None else smap).shape[:2]
    if smap is None:
        smap = np.zeros((*shape, 2), np.int32)  # only its shape is read with a tile
    lag = max(1, min(h, w, *shape) // 2)
    lags = np.abs(np.arange(-lag, lag + 1))
    pairs = (h - lags)[:, None] * (w - lags)[None, :].astype(np.float64)
    d = exemplar.shape[-1]
    ref = exemplar if reference is None else reference
    rh, rw = ref.shape[:2]
    group = max(1, CHUNK_BYTES // (5 * 8 * (max(h, rh) + lag) * (max(w, rw) + lag)))
    per_channel = []
    for c0 in range(0, d, group):
        ch = slice(c0, min(d, c0 + group))
        a_ex = autocorrelation(ref[..., ch], lag, wrap=False)
        part = None if tile is None else tile[..., ch]
        a_tile = _tile_autocorrelation(exemplar[..., ch], smap, part, lag, wrap, corners)
        per_channel.append(np.sum(np.abs(a_tile - a_ex) * pairs, axis=(1, 2)) / pairs.sum())
    var = np.var(exemplar.reshape(-1, d).astype(np.float64), axis=0)
    return var, np.concatenate(per_channel)


def edge_continuity(smap: np.ndarray, wrap: bool) -> tuple[np.ndarray, np.ndarray]:
    """Which right / down edges of a source map are continuous, and which exist.

    The edge from output texel p to q = p + e is continuous when
    ``S(q) = S(p) + e``: the exemplar has the two texels side by side too.

    Returns
    -------
    continuous : (2, Ho, Wo) bool, [0] right edges, [1] down edges
    valid : (2, Ho, Wo) bool, edges that exist (the last column/row only when ``wrap``)
    """
    return continuity(np.ascontiguousarray(smap, np.int32), wrap)


def coherent_regions(smap: np.ndarray, wrap: bool) -> np.ndarray:
    """Label the verbatim copies of a source map: (Ho, Wo) int32, one label per region.

    Two 4-neighbours are in the same region when the edge between them is
    continuous (:func:`edge_continuity`, across the wrap when ``wrap``); labels
    are numbered in raster order of each region's first texel.
    """
    return coherent_labels(np.ascontiguousarray(smap, np.int32), wrap)


def repetition(smap: np.ndarray, exemplar: tuple[int, int], wrap: bool) -> float:
    """Metric (d): fraction of texels in coherent regions above ``REPETITION_AREA`` of ``H x W``."""
    labels = coherent_regions(smap, wrap)
    area = np.bincount(labels.ravel())
    big = area > REPETITION_AREA * exemplar[0] * exemplar[1]
    return float(np.mean(big[labels]))


def score_vectors(
    exemplar: np.ndarray,
    smap: np.ndarray,
    wrap: bool,
    tile: np.ndarray | None = None,
    sample: bool = False,
) -> dict:
    """All four metrics of a source map over texel vectors.

    Parameters
    ----------
    exemplar : (H, W, D) float32
    smap : (Ho, Wo, 2) int32
    wrap : the tile is tileable (wrap-around edges count; circular autocorrelation)
    tile : (Ho, Wo, D) float32 or None; the tile's vectors if they are not
        exactly ``exemplar[smap]`` (e.g. another synthesizer's image)
    sample : estimate (a) and (c) from a seeded sample (module docstring)

    Returns
    -------
    dict : patch_coherence, seam_error, structure, repetition (floats, 0 = perfect)
    and coherence_variance_kept.
    """
    samples = SAMPLE_PATCHES if sample else COHERENCE_SAMPLES
    coh, kept = patch_coherence(exemplar, tile, smap if tile is None else None, samples)
    lag = max(1, min(*exemplar.shape[:2], *smap.shape[:2]) // 2)
    corners = windows(smap.shape[:2], WINDOW_LAGS * lag, SAMPLE_WINDOWS, wrap) if sample else None
    return {
        "patch_coherence": coh,
        "seam_error": seam_error(exemplar, smap, wrap),
        "structure": structure_distance(exemplar, tile, wrap, smap, corners),
        "repetition": repetition(smap, exemplar.shape[:2], wrap),
        "coherence_variance_kept": kept,
    }


def score(
    store: Store, smap: np.ndarray, wrap: bool, conditions: int = 32, sample: bool = False
) -> dict:
    """The metrics of a source map on a store's BTF (module docstring).

    Parameters
    ----------
    store : the opened store (its texels are the exemplar)
    smap : (Ho, Wo, 2) int32
    wrap : the tile is tileable
    conditions : at most this many conditions are read (seeded random sample)
    sample : the cheap estimate: at most :data:`SAMPLE_CONDITIONS` conditions,
        sampled patches and windows (module docstring)

    Returns
    -------
    dict : the metrics plus ``conditions_scored`` and ``sampled``.
    """
    idx = sample_conditions(store.n, min(conditions, SAMPLE_CONDITIONS) if sample else conditions)
    vals = texel_vectors(read_conditions(store, idx))
    return {
        **score_vectors(vals, smap, wrap, sample=sample),
        "conditions_scored": int(idx.size),
        "sampled": sample,
    }
