"""The exact rank-K floor of a BTF's factorizations (Eckart-Young), from its exact spectrum.

Each channel is the matrix ``A_c`` (n conditions x P texels, float32 as
:func:`~hdt_pipeline.store.read_conditions` gives it). By Eckart-Young the best
rank-K approximation of a matrix in Frobenius norm is its truncated SVD, so
``sum_{k > K} s_k^2`` is an error no rank-K factorization of that matrix can
beat: DFMF factorizes each ``A_c``, FMF1 the (conditions x channels) x texels
matrix ``F`` (the rows of every ``A_c`` stacked).

The top singular values are the square roots of the top eigenvalues of the
texel Grams ``A_c^T A_c`` and ``F^T F = sum_c A_c^T A_c`` (P x P), found by
ARPACK's Lanczos (:func:`scipy.sparse.linalg.eigsh`, relative tolerance
:data:`TOL` on each eigenvalue) on the operator ``x -> sum_c A_c^T (A_c x)``:
the Gram itself is never formed (forming it takes n P^2 products a channel,
3.4x the Lanczos run's at 128 px, measured). The matrices are held in float64
(a float32 product would bound the small values' accuracy by 1e-7 s_1); each
product is summed strip by strip of :data:`ROWS` conditions, in order, the
strips on the in-process engine's threads (one per core), each on one BLAS
thread, so the values are the same bytes at any thread count.

Memory: every channel in float64, ``8 C n P`` bytes (6.3 GB for 16,129
conditions at 128 x 128 texels), and ARPACK's ``ncv`` vectors of P.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.sparse.linalg import LinearOperator, eigsh

from hdt_pipeline.compute.engine import InProcess, cores
from hdt_pipeline.formats.factorize import BlockReader
from hdt_pipeline.threads import one_blas_thread

#: conditions per strip of a matrix-vector product
ROWS = 2048
#: ARPACK's relative tolerance on each eigenvalue
TOL = 1e-12


@dataclasses.dataclass(frozen=True)
class Spectrum:
    """The exact top singular values of a BTF's DFMF and FMF1 matrices.

    Attributes
    ----------
    s : (C, k) float64, per channel (``A_c``), descending
    s_fmf : (k,) float64, of the (conditions x channels) x texels matrix, descending
    norm2 : (C,) float64, ``||A_c||^2``
    """

    s: np.ndarray
    s_fmf: np.ndarray
    norm2: np.ndarray

    def floor(self, ks: tuple[int, ...]) -> float:
        """Relative RMSE of the best DFMF with ``ks[c]`` components in channel c."""
        kept = sum(float((self.s[c, :k] ** 2).sum()) for c, k in enumerate(ks))
        return _relative(kept, float(self.norm2.sum()))

    def fmf_floor(self, k: int) -> float:
        """Relative RMSE of the best FMF1 factorization of rank ``k``."""
        return _relative(float((self.s_fmf[:k] ** 2).sum()), float(self.norm2.sum()))

    def best_split(self, total: int) -> tuple[int, ...]:
        """Per channel K summing to ``total`` with the least DFMF floor: the ``total``
        largest values over every channel (each channel's are descending). Only the
        k held are known: a split that takes all k of a channel may not be the best."""
        c, k = self.s.shape
        top = np.argsort(-self.s.ravel(), kind="stable")[:total]
        return tuple(int(x) for x in np.bincount(top // k, minlength=c))


def _relative(kept: float, total: float) -> float:
    return float(np.sqrt(max(total - kept, 0.0) / total)) if total > 0 else 0.0


def hold(read: BlockReader, n: int, n_texels: int, n_channels: int, block: int) -> np.ndarray:
    """(C, n, P) float64: every channel's matrix, read ``block`` conditions at a time."""
    a = np.empty((n_channels, n, n_texels))
    for start in range(0, n, block):
        stop = min(n, start + block)
        x = np.asarray(read(start, stop), np.float32).reshape(stop - start, n_texels, n_channels)
        a[:, start:stop] = np.moveaxis(x, 2, 0)
    return a


def gram_product(a: np.ndarray, x: np.ndarray, engine: InProcess) -> np.ndarray:
    """(P,) float64: ``sum_c A_c^T (A_c x)`` for ``a`` (C', n, P) float64 and ``x`` (P,)
    float64, summed over channels and strips of :data:`ROWS` conditions in order."""
    parts = [(c, slice(r, r + ROWS)) for c in range(a.shape[0]) for r in range(0, a.shape[1], ROWS)]
    out = np.zeros(a.shape[2])
    for share in engine.map(lambda cr: a[cr].T @ (a[cr] @ x), parts):
        out += share
    return out


def top_singular_values(a: np.ndarray, k: int, engine: InProcess, seed: int = 0) -> np.ndarray:
    """(k,) float64, descending: the ``k`` largest singular values of the rows of every
    channel of ``a`` (C', n, P) float64 stacked, from ARPACK on their texel Gram
    (``eigsh``, ``which='LA'``, :data:`TOL`, a seeded start vector); k < P."""
    p = a.shape[2]
    op = LinearOperator(
        (p, p), matvec=lambda x: gram_product(a, np.ravel(x), engine), dtype=np.float64
    )
    v0 = np.random.default_rng(seed).standard_normal(p)
    w = eigsh(op, k=k, which="LA", tol=TOL, v0=v0, return_eigenvectors=False)
    return np.sqrt(np.clip(np.sort(w)[::-1], 0.0, None))


def spectrum(
    read: BlockReader, n: int, n_texels: int, n_channels: int, k: int, *, block: int = 256
) -> Spectrum:
    """The exact top ``k`` singular values of every channel and of the FMF1 matrix.

    Parameters
    ----------
    read : :data:`~hdt_pipeline.formats.factorize.BlockReader`, (b, H, W, C) float32
        blocks with H * W = ``n_texels``
    k : values wanted, capped at min(n, n_texels - 1) (ARPACK's limit)
    block : conditions read at a time
    """
    k = int(min(k, n, n_texels - 1))
    engine = InProcess(cores())
    a = hold(read, n, n_texels, n_channels, block)
    with one_blas_thread():
        norm2 = np.einsum("cnp,cnp->c", a, a)
        s = np.stack([top_singular_values(a[c : c + 1], k, engine) for c in range(n_channels)])
        s_fmf = top_singular_values(a, k, engine)
    return Spectrum(s=s, s_fmf=s_fmf, norm2=norm2)
