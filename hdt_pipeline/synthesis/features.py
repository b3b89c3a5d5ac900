"""The features synthesis matches on: read from the analysis group, normalised.

``hdt analyze`` writes ``analysis/features`` (H, W, K) float32: per texel, a
short vector summarising its appearance over the kept conditions. Synthesis
compares texels only through these vectors, never through the raw BTF.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import StoreError
from ..hashing import hash_json
from ..store import groups, has_group, read_group
from ..threads import on_one_blas_thread


@on_one_blas_thread
def pca_basis(x: np.ndarray, k: int, max_rows: int = 8192) -> tuple[np.ndarray, np.ndarray, float]:
    """Mean and leading principal axes of the rows of ``x``, and the variance they keep.

    Parameters
    ----------
    x : (n, d) float
    k : int >= 1 (capped at d)
    max_rows : the covariance is estimated from at most this many rows, taken
        at a regular stride (deterministic); the axes barely change and the
        cost drops proportionally on large inputs

    Returns
    -------
    mean : (d,) float64
    axes : (d, min(k, d)) float64, orthonormal columns by decreasing variance;
        signs fixed so that the largest loading of each axis is positive
        (deterministic across runs).
    kept : float in [0, 1], the fraction of the (sampled) variance the axes keep:
        the running sum of the covariance's eigenvalues (rounding negatives to
        0) at the last kept axis over the running sum of all, so it is at most
        1 by construction (a sum of non-negative terms never decreases) and
        exactly 1 when every axis is kept; 1 for constant rows.
    """
    x = np.asarray(x, dtype=np.float64)
    mean = x.mean(axis=0)
    stride = max(1, -(-x.shape[0] // max_rows))
    xc = x[::stride] - mean
    cov = xc.T @ xc / max(1, xc.shape[0] - 1)
    vals, vecs = np.linalg.eigh(cov)
    order = np.argsort(vals)[::-1]
    n_axes = min(k, x.shape[1])
    vecs = vecs[:, order[:n_axes]]
    flip = np.sign(vecs[np.argmax(np.abs(vecs), axis=0), np.arange(vecs.shape[1])])
    running = np.cumsum(np.maximum(vals[order], 0.0))
    kept = float(running[n_axes - 1] / running[-1]) if running[-1] > 0 else 1.0
    return mean, vecs * flip, kept


@on_one_blas_thread
def principal_components(x: np.ndarray, k: int) -> np.ndarray:
    """Rows of ``x`` (n, d) projected onto their ``k`` leading principal axes: (n, k') float32."""
    mean, axes, _ = pca_basis(x, k)
    return ((np.asarray(x, dtype=np.float64) - mean) @ axes).astype(np.float32)


def normalise(features: np.ndarray, max_features: int) -> np.ndarray:
    """Centre, reduce to at most ``max_features`` by PCA, and scale to unit mean energy.

    After this, the mean of ``||f - mean||^2`` over texels is 1, so the squared
    distance of two unrelated texels is 2 on average: thresholds are relative.

    Returns
    -------
    (H, W, K') float32, C-contiguous.
    """
    h, w, k = features.shape
    flat = np.asarray(features, dtype=np.float64).reshape(h * w, k)
    if k > max_features:
        flat = principal_components(flat, max_features).astype(np.float64)
    flat = flat - flat.mean(axis=0)
    energy = float(np.mean(np.sum(flat * flat, axis=1)))
    if energy > 0:
        flat = flat / np.sqrt(energy)
    return np.ascontiguousarray(flat.reshape(h, w, -1), dtype=np.float32)


def load_features(store_path: str | Path, shape: tuple[int, int]) -> tuple[np.ndarray, str]:
    """The analysis features of a store and a hash identifying the analysis.

    Parameters
    ----------
    store_path : the .hdt store
    shape : (H, W) the exemplar size the features must have

    Returns
    -------
    features : (H, W, K) float32 as stored
    analysis_hash : sha256 of the analysis group's attributes (they hold the
        checksums of its arrays, so this changes whenever the analysis does)

    Raises
    ------
    StoreError : no analysis group (run ``hdt analyze`` first), no ``features``
        array, one whose shape does not match the texels, or a damaged file.
    """
    if not has_group(store_path, groups.ANALYSIS):
        raise StoreError(
            str(store_path),
            "store has no analysis; run `hdt analyze` on it before `hdt synthesize`",
            field=groups.ANALYSIS,
        )
    arrays, attrs = read_group(store_path, groups.ANALYSIS, only=(groups.FEATURES,))
    feats = arrays.get(groups.FEATURES)
    field = f"{groups.ANALYSIS}/{groups.FEATURES}"
    if feats is None or feats.ndim != 3 or tuple(feats.shape[:2]) != tuple(shape):
        got = "none" if feats is None else str(tuple(feats.shape))
        raise StoreError(
            str(store_path),
            f"{field} must be (H, W, K) = ({shape[0]}, {shape[1]}, K), got {got}",
            field=field,
        )
    if not np.all(np.isfinite(feats)):
        raise StoreError(str(store_path), f"{field} holds NaN or inf", field=field)
    return np.asarray(feats, dtype=np.float32), hash_json(attrs)
