"""Per-texel features over the kept conditions, and how well they preserve distances.

A texel's *vector* is its value under every kept condition and channel:
``V[t] = texels[kept, y, x, :]`` flattened, ``D = k * C`` numbers
(:func:`hdt_pipeline.tiles.texel_vectors`). Synthesis
matches texels by the distance between these vectors; the paper used the exact
SAD between them. Here they are centred and projected on their first ``K``
principal components (randomized SVD), so that the Euclidean distance between
``K``-dimensional features approximates the Euclidean distance between the full
vectors, at a fraction of the cost. It never exceeds it (a projection), and the
shortfall is bounded by the unexplained variance, which is recorded.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..threads import on_one_blas_thread
from . import _kernels

#: Below this vector length the principal components are computed exactly.
EXACT_MAX_DIM = 1024
#: Largest exemplar (texels) for the exact pairwise SAD table (T x T float32).
EXACT_SAD_MAX_TEXELS = 64 * 64
#: Extra random directions of the range finder, and its power iterations.
OVERSAMPLE = 10
POWER_ITERATIONS = 3


@dataclasses.dataclass(frozen=True)
class Projection:
    """Principal-component projection of texel vectors.

    Attributes
    ----------
    mean : (D,) float32, the centre of the vectors
    components : (K, D) float32, orthonormal rows, strongest first; the sign of
        each row makes its largest-magnitude entry positive
    features : (T, K) float32, ``(V - mean) @ components.T``
    explained_variance : (K,) float64, variance along each component
    total_variance : float, summed variance of all D coordinates
    method : "exact" (eigen-decomposition) or "randomized"
    """

    mean: np.ndarray
    components: np.ndarray
    features: np.ndarray
    explained_variance: np.ndarray
    total_variance: float
    method: str

    @property
    def explained_ratio(self) -> float:
        """Fraction of the variance the components keep, in [0, 1].

        Exact: a prefix of the eigenvalues' running sum over the whole sum, at
        most 1 by construction. Randomized: the sketch's variance can exceed the
        directly summed trace only by rounding, when the data's rank is at most
        ``K``; that excess is cut at 1.
        """
        if self.total_variance <= 0:
            return 1.0
        running = np.cumsum(self.explained_variance)
        return min(1.0, float(running[-1]) / self.total_variance) if running.size else 0.0


def _orthonormal(a: np.ndarray) -> np.ndarray:
    return np.linalg.qr(a)[0]


def _fix_signs(components: np.ndarray) -> np.ndarray:
    pivot = np.argmax(np.abs(components), axis=1)
    signs = np.sign(components[np.arange(components.shape[0]), pivot])
    return components * np.where(signs == 0, 1.0, signs)[:, None]


@on_one_blas_thread
def principal_components(vectors: np.ndarray, k: int, seed: int) -> Projection:
    """Project texel vectors on their first ``k`` principal components.

    Vectors up to :data:`EXACT_MAX_DIM` long use the exact eigen-decomposition
    of the covariance; longer ones a randomized range finder (Halko, Martinsson &
    Tropp 2011, with :data:`POWER_ITERATIONS` power iterations and
    :data:`OVERSAMPLE` extra directions) seeded by ``seed``: deterministic.

    Parameters
    ----------
    vectors : (T, D) float32
    k : components wanted; capped at ``min(T, D)``
    seed : int, seeds the random test matrix

    Returns
    -------
    :class:`Projection`
    """
    T, D = vectors.shape
    k = int(min(k, T, D))
    mean = vectors.mean(axis=0, dtype=np.float64)
    centred = (vectors - mean.astype(np.float32)).astype(np.float32)
    denom = max(T - 1, 1)
    total = float(np.einsum("ij,ij->", centred, centred, dtype=np.float64) / denom)
    if D <= EXACT_MAX_DIM or k + OVERSAMPLE >= min(T, D):
        cov = centred.T.astype(np.float64) @ centred.astype(np.float64) / denom
        vals, vecs = np.linalg.eigh(cov)
        top = np.argsort(vals, kind="stable")[::-1][:k]
        comps = vecs[:, top].T
        variance = np.maximum(vals[top], 0.0)
        # the trace as the running sum of the same sorted eigenvalues: the kept
        # variance is a prefix of that sum, so the ratio cannot round past 1
        total = float(np.cumsum(np.maximum(vals[np.argsort(vals, kind="stable")[::-1]], 0.0))[-1])
        method = "exact"
    else:
        rng = np.random.default_rng(seed)
        omega = rng.standard_normal((D, k + OVERSAMPLE)).astype(np.float32)
        q = _orthonormal(centred @ omega)
        for _ in range(POWER_ITERATIONS):
            q = _orthonormal(centred @ _orthonormal(centred.T @ q))
        small = (q.T @ centred).astype(np.float64)
        _, s, vt = np.linalg.svd(small, full_matrices=False)
        comps = vt[:k]
        variance = s[:k] ** 2 / denom
        method = "randomized"
    comps = _fix_signs(comps).astype(np.float32)
    return Projection(
        mean=mean.astype(np.float32),
        components=comps,
        features=np.ascontiguousarray(centred @ comps.T, dtype=np.float32),
        explained_variance=np.asarray(variance, dtype=np.float64),
        total_variance=total,
        method=method,
    )


def _pair_distances(vectors: np.ndarray, a: np.ndarray, b: np.ndarray, chunk: int = 4096):
    """L2 and L1 distances of rows a[i], b[i] of (T, D) vectors: two (P,) float64."""
    l2 = np.empty(a.size)
    l1 = np.empty(a.size)
    for s in range(0, a.size, chunk):
        d = vectors[a[s : s + chunk]].astype(np.float64) - vectors[b[s : s + chunk]]
        l2[s : s + chunk] = np.sqrt(np.einsum("ij,ij->i", d, d))
        l1[s : s + chunk] = np.abs(d).sum(axis=1)
    return l2, l1


@on_one_blas_thread
def distance_agreement(
    vectors: np.ndarray, features: np.ndarray, pairs: int, seed: int
) -> dict[str, float]:
    """How well feature distances follow full texel-vector distances, on random pairs.

    Parameters
    ----------
    vectors : (T, D) float32 full texel vectors
    features : (T, K) float32
    pairs : number of random texel pairs (distinct texels), seeded by ``seed``

    Returns
    -------
    dict : ``pairs``; ``pearson_l2`` (feature vs full Euclidean distance);
    ``spearman_sad`` (rank correlation of feature distance with the full SAD, the
    paper's measure); ``rel_error_median`` / ``rel_error_p95`` of
    ``|d_feature - d_full| / d_full`` over pairs with ``d_full > 0``.
    """
    T = vectors.shape[0]
    rng = np.random.default_rng(seed)
    a = rng.integers(0, T, pairs)
    b = rng.integers(0, T, pairs)
    keep = a != b
    a, b = a[keep], b[keep]
    full_l2, full_l1 = _pair_distances(vectors, a, b)
    feat_l2, _ = _pair_distances(features, a, b)
    pos = full_l2 > 0
    rel = np.abs(feat_l2[pos] - full_l2[pos]) / full_l2[pos]
    return {
        "pairs": int(a.size),
        "pearson_l2": _correlation(feat_l2, full_l2),
        "spearman_sad": _rank_correlation(feat_l2, full_l1),
        "rel_error_median": float(np.median(rel)) if rel.size else 0.0,
        "rel_error_p95": float(np.percentile(rel, 95)) if rel.size else 0.0,
    }


def _correlation(x: np.ndarray, y: np.ndarray) -> float:
    if x.size < 2 or np.std(x) == 0 or np.std(y) == 0:
        return 1.0 if np.allclose(x, y) else 0.0
    return float(np.corrcoef(x, y)[0, 1])


def average_ranks(x: np.ndarray) -> np.ndarray:
    """(n,) float64 ranks 1..n of ``x`` (n,), ties given their mean rank.

    What ``scipy.stats.rankdata(x)`` gives; written here because importing
    ``scipy.stats`` alone costs every ``hdt analyze`` about 0.6 s of CPU (#16).
    """
    order = np.argsort(x, kind="stable")
    xs = x[order]
    first = np.r_[True, xs[1:] != xs[:-1]]
    starts = np.flatnonzero(first)
    counts = np.diff(np.r_[starts, x.size])
    ranks = np.empty(x.size, np.float64)
    ranks[order] = np.repeat(starts + (counts + 1) / 2, counts)
    return ranks


def _rank_correlation(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation of (n,) ``x`` and ``y``."""
    if x.size < 2 or np.std(x) == 0 or np.std(y) == 0:
        return 1.0 if np.allclose(x, y) else 0.0
    return _correlation(average_ranks(x), average_ranks(y))


def exact_sad(vectors: np.ndarray) -> np.ndarray:
    """The paper's table: SAD between every pair of texel vectors.

    Parameters
    ----------
    vectors : (T, D) float32, T at most :data:`EXACT_SAD_MAX_TEXELS`

    Returns
    -------
    (T, T) float32, ``sum over kept conditions and channels of |v_a - v_b|``.
    """
    return _kernels.sad_table(np.ascontiguousarray(vectors, dtype=np.float32))


def sad_agreement(
    table: np.ndarray, features: np.ndarray, pairs: int, seed: int
) -> dict[str, float]:
    """How well feature distances stand in for the exact SAD table.

    Returns
    -------
    dict : ``pearson`` over all pairs (upper triangle); ``spearman`` over
    ``pairs`` random pairs; ``nn_match`` the fraction of texels whose nearest
    texel by feature distance is their nearest by SAD; ``nn_sad_ratio`` the mean
    of SAD(t, nearest by feature) / SAD(t, nearest by SAD) (1 = as good a
    match as the exact table finds).
    """
    T = table.shape[0]
    f = features.astype(np.float64)
    sq = np.einsum("ij,ij->i", f, f)
    dist = np.sqrt(np.maximum(sq[:, None] + sq[None, :] - 2.0 * f @ f.T, 0.0))
    iu = np.triu_indices(T, 1)
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, iu[0].size, min(pairs, iu[0].size))
    np.fill_diagonal(dist, np.inf)
    sad = table.astype(np.float64)
    np.fill_diagonal(sad, np.inf)
    nn_feat = np.argmin(dist, axis=1)
    nn_sad = np.argmin(sad, axis=1)
    rows = np.arange(T)
    best = sad[rows, nn_sad]
    got = sad[rows, nn_feat]
    ratio = np.where(best > 0, got / np.where(best > 0, best, 1.0), 1.0)
    np.fill_diagonal(dist, 0.0)
    np.fill_diagonal(sad, 0.0)
    return {
        "pearson": _correlation(dist[iu], sad[iu]),
        "spearman": _rank_correlation(dist[iu][pick], sad[iu][pick]),
        "nn_match": float(np.mean(nn_feat == nn_sad)),
        "nn_sad_ratio": float(np.mean(ratio)),
    }
