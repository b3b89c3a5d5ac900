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

Each pass is one task per block of conditions (:class:`_BlockTask`: read the
block, apply :func:`range_block`, :func:`corange_block` or :func:`projection_block`)
on the compute engine (:func:`hdt_pipeline.compute.current`: in process by
default, or Dask workers, which then read the source themselves); the shares are
stacked or summed here in block order, so the factors are the same bytes on any
engine. A task returns ``b x l`` (``A Omega``), ``texels x l`` (``A^T Q``) or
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
class _BlockTask:
    """One pass's work on a block of conditions, as a task: read it, apply a per-block kernel.

    With ``omega`` the kernel is :func:`range_block` (item's rows unused); else ``kernel``
    (:func:`corange_block` or :func:`projection_block`) on the item's rows of ``Q_c``.
    """

    read: BlockReader
    kernel: Callable | None = None
    omega: list[np.ndarray] | None = None

    def __call__(self, item: tuple[int, int, list[np.ndarray] | None]):
        """(start, stop, q_rows or None) -> the kernel's share of the block."""
        start, stop, q_rows = item
        a = _block(self.read, start, stop)
        with one_blas_thread():
            if self.omega is not None:
                return range_block(a, self.omega)
            return self.kernel(q_rows, a)


def _passes(read: BlockReader, n: int, block: int, task: _BlockTask, q=None):
    """One pass over the blocks on the engine: (start, stop, the task's share), in block order."""
    bounds = [(start, min(n, start + block)) for start in range(0, n, block)]
    items = ((a, b, None if q is None else [qc[a:b] for qc in q]) for a, b in bounds)
    for (start, stop), out in zip(bounds, current().map(task, items), strict=True):
        yield start, stop, out


def _orth(y: np.ndarray) -> np.ndarray:
    return np.linalg.qr(y, mode="reduced")[0]


# Per-block kernels: each takes one block of conditions ``a`` ((C, b, P) float32, as
# ``_block`` reads it) and returns that block's share; a pass is their rows stacked
# (range_block) or their sum in block order (corange_block, projection_block), so any
# engine that maps them over blocks and reduces in order gives the same factors.
def range_block(a: np.ndarray, omega: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The block's rows of ``Y_c = A_c Omega_c`` and its squared norm per channel.

    Parameters
    ----------
    a : (C, b, P) float32, one block of conditions
    omega : C arrays (P, l) float64

    Returns
    -------
    y : (C, b, l) float64; norm2 : (C,) float64
    """
    y = np.empty((a.shape[0], a.shape[1], omega[0].shape[1]))
    norm2 = np.empty(a.shape[0])
    for c in range(a.shape[0]):
        ac = a[c].astype(np.float64)
        y[c] = ac @ omega[c]
        norm2[c] = float(np.einsum("ij,ij->", ac, ac))
    return y, norm2


def corange_block(q_rows: list[np.ndarray], a: np.ndarray) -> np.ndarray:
    """The block's share of ``A_c^T Q_c``: (C, P, l) float64, from ``q_rows`` C arrays
    (b, l) (the block's rows of ``Q_c``) and ``a`` (C, b, P) float32."""
    return np.stack([(q.T @ a[c].astype(np.float64)).T for c, q in enumerate(q_rows)])


def projection_block(q_rows: list[np.ndarray], a: np.ndarray) -> np.ndarray:
    """The block's share of ``B_c = Q_c^T A_c``: (C, l, P) float64 (arguments as
    :func:`corange_block`)."""
    return np.stack([q.T @ a[c].astype(np.float64) for c, q in enumerate(q_rows)])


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

    The passes over the data call :func:`range_block`, :func:`corange_block` and
    :func:`projection_block` on each block of conditions, in order.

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

    def range_pass(what: str) -> tuple[np.ndarray, np.ndarray]:
        y = np.zeros((n_channels, n, rank))
        norm2 = np.zeros(n_channels)
        for start, stop, (rows, block_norm2) in _passes(
            read, n, block, _BlockTask(read, omega=omega)
        ):
            y[:, start:stop] = rows
            norm2 += block_norm2
            tick(stop - start, what)
        return y, norm2

    def summed_pass(kernel, shape: tuple[int, ...], what: str) -> np.ndarray:
        out = np.zeros(shape)
        for start, stop, share in _passes(read, n, block, _BlockTask(read, kernel), q):
            out += share
            tick(stop - start, what)
        return out

    y, norm2 = range_pass("factorize: range")
    q = [_orth(y[c]) for c in range(n_channels)]
    for _ in range(power_iterations):
        z = summed_pass(corange_block, (n_channels, n_texels, rank), "factorize: power iteration")
        omega = [_orth(z[c]) for c in range(n_channels)]
        del z
        y, _ = range_pass("factorize: power iteration")
        q = [_orth(y[c]) for c in range(n_channels)]
    bmat = summed_pass(projection_block, (n_channels, rank, n_texels), "factorize: projection")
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
