"""The full quality metrics (``--metrics full``) over blocks of conditions, on the engine.

:func:`score_blocks` scores a source map on ``conditions`` conditions of a
store (a seeded sample; every one when the store has no more) without ever
holding their texel vectors together: the conditions are cut into blocks of at
most :data:`BLOCK_BYTES` of float32 vectors, and each block is a task on the
compute engine (:func:`hdt_pipeline.compute.current`) that reads the store
**by path** itself (a Dask worker opens it once) and returns partial sums.
The client adds them in block order, so the metrics are the same bytes on
every engine (all products on one BLAS thread, as the factorization's).

What each metric of :mod:`.metrics` needs is a sum over the vectors' dimensions:

(b) seam error: the edge costs are squared distances, summed per block; the
    normalising energy ``E`` is the sum of the dimensions' variances.
(c) structure: ``sum_d var_d s_d / sum_d var_d`` with ``s_d`` the channel's
    autocorrelation distance (:func:`~.metrics.structure_terms`).
(a) patch coherence: the patch search runs in the exemplar's 8 leading
    principal components. They are found by a randomized range finder over
    the blocks (Halko, Martinsson & Tropp 2011): ``Y = sum_b X_b Omega_b``
    (``X_b`` the block's centred vectors, texels x dims; ``Omega_b`` Gaussian,
    seeded by the block's first condition), :data:`POWER_ITERATIONS` passes
    ``Y = sum_b X_b (X_b^T Q)``, then ``C = sum_b (X_b^T Q)^T (X_b^T Q)``
    (l x l); with ``C = W L W^T`` the projected exemplar is ``Q W_k L_k^(1/2)``.
    Up to :data:`EXACT_DIMS` dimensions (the default 32 conditions of RGB: 96)
    ``l`` is all of them and ``Q`` spans every vector: the exact PCA, no power
    iteration (:func:`~.metrics.score`'s to rounding where it reads every
    texel, up to 8192); past it ``l = 16`` and the projection is the
    randomized estimate.
(d) repetition reads the source map only (the client).

Passes over the data: 2, or ``2 + POWER_ITERATIONS`` past :data:`EXACT_DIMS`.
Memory, per task: the block (at most 64 MB float32) and its centred float64
copy, the structure's FFT arrays (:data:`~.metrics.CHUNK_BYTES`), the source
map, and ``texels x l`` float64 in and out (at 400 x 400: 20 MB for l = 16,
at most 164 MB for l = 128). Client: ``Y`` and ``Q`` (``texels x l`` float64
each), ``2 x workers`` results in flight, the projected exemplar (texels x 8
float32). None of it grows with the number of conditions.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np

from ..compute import current
from ..store import open_store, read_conditions
from ..threads import one_blas_thread
from ._kernels import seam_sums
from .metrics import (
    COHERENCE_DIMS,
    COHERENCE_SAMPLES,
    METRIC_SEED,
    projected_coherence,
    repetition,
    sample_conditions,
    structure_terms,
    texel_vectors,
)

#: Float32 texel vectors a task reads at once (whole conditions; at least one).
BLOCK_BYTES = 64 * 2**20
#: Up to this many dimensions (conditions x channels) the range finder takes them all: exact PCA.
EXACT_DIMS = 128
#: Past EXACT_DIMS: columns of the range finder beyond the COHERENCE_DIMS kept.
OVERSAMPLE = 8
#: Past EXACT_DIMS: power iterations of the range finder (one more pass each).
POWER_ITERATIONS = 1


@functools.lru_cache(maxsize=4)
def _opened(path: Path):
    return open_store(path)


@dataclasses.dataclass(frozen=True)
class _BlockSums:
    """A task: one block of conditions of the store at ``path`` against the source map.

    ``item`` is ``(conditions, q)``: the block's (b,) int64 condition indices,
    and None for the first pass, or ``Q`` (texels x l float64) for the others.
    """

    path: Path
    smap: np.ndarray
    wrap: bool
    width: int
    last: bool = False

    def vectors(self, conditions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(H, W, D_b) float32 vectors and their centred (H*W, D_b) float64 copy."""
        vals = texel_vectors(read_conditions(_opened(self.path), conditions))
        xc = vals.reshape(-1, vals.shape[-1]).astype(np.float64)
        xc -= xc.mean(axis=0)
        return vals, xc

    def __call__(self, item: tuple[np.ndarray, np.ndarray | None]) -> dict:
        """First pass: the sums of (b), (c) and ``X_b Omega_b``; then ``X_b X_b^T Q``, or
        on the ``last`` pass ``(X_b^T Q)^T (X_b^T Q)``."""
        conditions, q = item
        vals, xc = self.vectors(conditions)
        with one_blas_thread():
            if q is not None:
                z = xc.T @ q
                return {"c": z.T @ z} if self.last else {"y": xc @ z}
            seam, edges = seam_sums(vals, self.smap, self.wrap)
            var, per_channel = structure_terms(vals, None, self.wrap, self.smap)
            rng = np.random.default_rng([METRIC_SEED, int(conditions[0])])
            omega = rng.standard_normal((xc.shape[1], self.width))
            return {
                "y": xc @ omega,
                "squares": float(np.einsum("ij,ij->", xc, xc)),
                "seam": float(seam.sum()),
                "edges": int(edges.sum()),
                "weighted": float(np.sum(var * per_channel)),
                "var": float(var.sum()),
                "structure_sum": float(per_channel.sum()),
            }


def _pass(task: _BlockSums, blocks: list[np.ndarray], q: np.ndarray | None) -> dict:
    """Every block's result on the engine, summed key by key in block order."""
    total: dict = {}
    for out in current().map(task, ((b, q) for b in blocks)):
        for key, value in out.items():
            total[key] = total[key] + value if key in total else value
    return total


def blocks_of(conditions: np.ndarray, texels: int, channels: int, block_bytes: int) -> list:
    """Consecutive runs of ``conditions`` of at most ``block_bytes`` float32 vectors each."""
    per = max(1, block_bytes // (texels * channels * 4))
    return [conditions[i : i + per] for i in range(0, conditions.size, per)]


def score_blocks(
    store_path: str | Path,
    smap: np.ndarray,
    wrap: bool,
    conditions: int = 32,
    block_bytes: int | None = None,
) -> dict:
    """The full metrics of a source map on a store's BTF, block by block on the engine.

    Parameters
    ----------
    store_path : the .hdt store (its texels are the exemplar); the tasks open it by path
    smap : (Ho, Wo, 2) int32
    wrap : the tile is tileable
    conditions : at most this many conditions (seeded sample, :func:`~.metrics.sample_conditions`)
    block_bytes : float32 vector bytes of one task's block (default :data:`BLOCK_BYTES`)

    Returns
    -------
    dict : patch_coherence, seam_error, structure, repetition, coherence_variance_kept,
    conditions_scored, sampled (False); as :func:`~.metrics.score`.
    """
    store = open_store(store_path)
    h, w, channels = store.shape
    idx = sample_conditions(store.n, conditions)
    blocks = blocks_of(idx, h * w, channels, block_bytes or BLOCK_BYTES)
    dims = idx.size * channels
    exact = dims <= EXACT_DIMS
    width = int(min(dims if exact else COHERENCE_DIMS + OVERSAMPLE, h * w, dims))
    task = _BlockSums(store.path, np.ascontiguousarray(smap, np.int32), wrap, width)
    first = _pass(task, blocks, None)
    with one_blas_thread():
        q = np.linalg.qr(first["y"], mode="reduced")[0]
        for _ in range(0 if exact else POWER_ITERATIONS):
            q = np.linalg.qr(_pass(task, blocks, q)["y"], mode="reduced")[0]
        gram = _pass(dataclasses.replace(task, last=True), blocks, q)["c"]
        vals, vecs = np.linalg.eigh(gram)
    order = np.argsort(vals)[::-1][: min(COHERENCE_DIMS, width)]
    lam = np.clip(vals[order], 0.0, None)
    proj = (q @ vecs[:, order] * np.sqrt(lam)).astype(np.float32).reshape(h, w, -1)
    energy = first["squares"] / (h * w) or 1.0  # as metrics._energy: constant vectors
    var = first["var"]
    edges = first["edges"] // len(blocks)  # every block counts the same edges
    return {
        "patch_coherence": projected_coherence(proj, smap, COHERENCE_SAMPLES),
        "seam_error": first["seam"] / (edges * 2.0 * energy) if edges else 0.0,
        "structure": first["weighted"] / var if var > 0 else first["structure_sum"] / dims,
        "repetition": repetition(smap, (h, w), wrap),
        "coherence_variance_kept": float(lam.sum() / first["squares"])
        if first["squares"] > 0
        else 1.0,
        "conditions_scored": int(idx.size),
        "sampled": False,
    }
