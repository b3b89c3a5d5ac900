"""Streaming randomized SVD of a BTF, one factorization per channel.

Each channel is the matrix ``A_c`` (conditions x texels). The data is read a
block of conditions at a time, never whole (Halko, Martinsson & Tropp 2011,
algorithms 4.1/4.4 with the passes over rows):

1. pass: ``Y_c = A_c Omega`` (one Gaussian ``Omega``, texels x l, for every
   channel) and ``||A_c||^2``; ``Q_c = orth(Y_c)``;
2. optional power iterations, two passes each: ``Omega_c = orth(A_c^T Q_c)``,
   ``Q_c = orth(A_c Omega_c)``;
3. pass: ``B_c = Q_c^T A_c`` (l x texels), then ``B_c = W S V^T`` exactly.

``U_c = Q_c W`` and ``SxV_c = V S`` (the Bonn layout keeps the singular values
in S*V). The rank-K truncation is the orthogonal projection of ``A_c`` onto the
first K columns of ``U_c``, so its error is exact without another pass:
``||A_c - A_K||^2 = ||A_c||^2 - sum_{k<=K} s_k^2``.

Memory: ``Omega`` (texels x l), per channel ``Y`` (conditions x l) and ``B``
(l x texels), all float64 (the error identity subtracts two close sums), plus one
block of conditions (read as float32, one channel at a time in float64).

Each pass is one task per block of conditions (:class:`_BlockProducts`: read
the block, multiply) on the compute engine (:func:`hdt_pipeline.compute.current`:
in process by default, or Dask workers, which then read the source
themselves); the products are summed here in block order, so the factors are
the same bytes on any engine. A task returns ``b x l`` (``A Omega``) or
``l x texels`` (``Q^T A``) per channel; at most ``2 x workers`` are in flight.
Every product and decomposition runs on one BLAS thread
(:func:`hdt_pipeline.threads.one_blas_thread`, held by the thread that runs the
passes): OpenBLAS's sums depend on its thread count, and the bytes must not.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ..compute import current
from ..errors import ParameterError
from ..threads import one_blas_thread

#: read(start, stop) -> (stop - start, H, W, C) float32 block of conditions.
BlockReader = Callable[[int, int], np.ndarray]
Progress = Callable[[int, int, str], None]


@dataclasses.dataclass(frozen=True)
class Sketch:
    """The rank-l factorization of every channel before truncation.

    Attributes
    ----------
    u : (C, n, l) float64, orthonormal columns
    s : (C, l) float64, singular values, descending
    vt : (C, l, P) float64, orthonormal rows
    norm2 : (C,) float64, squared Frobenius norm of each channel
    passes : passes made over the data
    """

    u: np.ndarray
    s: np.ndarray
    vt: np.ndarray
    norm2: np.ndarray
    passes: int

    def relative_errors(self) -> np.ndarray:
        """(C, l) float64: relative RMSE ``||A - A_K|| / ||A||`` of rank K = 1..l."""
        kept = np.cumsum(self.s**2, axis=1)
        norm2 = self.norm2[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.sqrt(np.clip(norm2 - kept, 0.0, None) / norm2)
        return np.where(norm2 > 0, rel, 0.0)


def _block(read: BlockReader, start: int, stop: int) -> np.ndarray:
    """Conditions start..stop as (C, b, P) float32 C-contiguous."""
    a = np.asarray(read(start, stop), dtype=np.float32)
    b = a.shape[0]
    return np.ascontiguousarray(a.reshape(b, -1, a.shape[-1]).transpose(2, 0, 1))


@dataclasses.dataclass(frozen=True)
class _BlockProducts:
    """One pass's work on a block of conditions ``A_c`` (b x P per channel): a task.

    With ``right`` (per channel P x l float64): ``A_c right_c`` and ``||A_c||^2``;
    else the item's ``left`` (per channel b x l, rows of ``Q_c``): ``left_c^T A_c``.
    """

    read: BlockReader
    right: list[np.ndarray] | None = None

    def __call__(self, item: tuple[int, int, list[np.ndarray] | None]) -> list:
        """(start, stop, left) -> per channel ``(A_c right_c, ||A_c||^2)`` or ``left_c^T A_c``."""
        start, stop, left = item
        a = _block(self.read, start, stop)
        out = []
        with one_blas_thread():
            for c in range(a.shape[0]):
                ac = a[c].astype(np.float64)
                if left is None:
                    out.append((ac @ self.right[c], float(np.einsum("ij,ij->", ac, ac))))
                else:
                    out.append(left[c].T @ ac)
        return out


def _passes(
    read: BlockReader,
    n: int,
    block: int,
    right: list[np.ndarray] | None = None,
    q: list[np.ndarray] | None = None,
):
    """One pass over the blocks on the engine: (start, stop, :class:`_BlockProducts` result)."""
    bounds = [(start, min(n, start + block)) for start in range(0, n, block)]
    items = ((a, b, None if q is None else [qc[a:b] for qc in q]) for a, b in bounds)
    for (start, stop), out in zip(
        bounds, current().map(_BlockProducts(read, right), items), strict=True
    ):
        yield start, stop, out


def _orth(y: np.ndarray) -> np.ndarray:
    return np.linalg.qr(y, mode="reduced")[0]


def sketch(
    read: BlockReader,
    n: int,
    n_texels: int,
    n_channels: int,
    rank: int,
    *,
    power_iterations: int = 0,
    seed: int = 0,
    block: int = 16,
    progress: Progress | None = None,
) -> Sketch:
    """Randomized SVD of every channel of a source of ``n`` conditions.

    Parameters
    ----------
    read : :data:`BlockReader`, blocks of (b, H, W, C) with H * W = ``n_texels``
    rank : sketch size l (components + oversampling), capped at min(n, n_texels)
    power_iterations : extra pairs of passes that sharpen the spectrum
    block : conditions read at a time
    """
    with one_blas_thread():
        return _sketch(read, n, n_texels, n_channels, rank, power_iterations, seed, block, progress)


def _sketch(read, n, n_texels, n_channels, rank, power_iterations, seed, block, progress) -> Sketch:
    """:func:`sketch`'s passes (on one BLAS thread)."""
    rank = int(min(rank, n, n_texels))
    rng = np.random.default_rng(seed)
    omega = [rng.standard_normal((n_texels, rank))] * n_channels
    total = (2 + 2 * power_iterations) * n
    done = 0

    def tick(stop_minus_start: int, what: str) -> None:
        nonlocal done
        done += stop_minus_start
        if progress is not None:
            progress(done, total, what)

    y = np.zeros((n_channels, n, rank))
    norm2 = np.zeros(n_channels)
    for start, stop, out in _passes(read, n, block, right=omega):
        for c, (rows, sq) in enumerate(out):
            y[c, start:stop] = rows
            norm2[c] += sq
        tick(stop - start, "factorize: range")
    q = [_orth(y[c]) for c in range(n_channels)]
    for _ in range(power_iterations):
        z = np.zeros((n_channels, n_texels, rank))
        for start, stop, out in _passes(read, n, block, q=q):
            for c in range(n_channels):
                z[c] += out[c].T
            tick(stop - start, "factorize: power iteration")
        omega = [_orth(z[c]) for c in range(n_channels)]
        del z
        for start, stop, out in _passes(read, n, block, right=omega):
            for c, (rows, _) in enumerate(out):
                y[c, start:stop] = rows
            tick(stop - start, "factorize: power iteration")
        q = [_orth(y[c]) for c in range(n_channels)]
    bmat = np.zeros((n_channels, rank, n_texels))
    for start, stop, out in _passes(read, n, block, q=q):
        for c in range(n_channels):
            bmat[c] += out[c]
        tick(stop - start, "factorize: projection")
    u = np.empty((n_channels, n, rank))
    s = np.empty((n_channels, rank))
    vt = np.empty((n_channels, rank, n_texels))
    for c in range(n_channels):
        w, s[c], vt[c] = np.linalg.svd(bmat[c], full_matrices=False)
        u[c] = q[c] @ w
    return Sketch(u=u, s=s, vt=vt, norm2=norm2, passes=2 + 2 * power_iterations)


def choose_components(
    sk: Sketch, components: int | tuple[int, ...] | None, max_error: float | None
) -> tuple[int, ...]:
    """Per-channel K: ``components`` (capped at the sketch size) or the least meeting ``max_error``.

    Raises
    ------
    ParameterError : ``max_error`` not reached within the sketch (field ``max_error``).
    """
    n_channels, rank = sk.s.shape
    if components is not None:
        ks = (components,) * n_channels if np.isscalar(components) else tuple(components)
        return tuple(int(min(k, rank)) for k in ks)
    rel = sk.relative_errors()
    out = []
    for c in range(n_channels):
        ok = np.flatnonzero(rel[c] <= max_error)
        if ok.size == 0:
            raise ParameterError(
                "max_error",
                f"relative RMSE {max_error:g} not reached with {rank} components in channel {c} "
                f"(best {rel[c, -1]:.3g}); raise max_components",
                value=max_error,
            )
        out.append(int(ok[0]) + 1)
    return tuple(out)
