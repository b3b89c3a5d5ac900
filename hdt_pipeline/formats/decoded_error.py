"""The relative RMSE of truncated factors after decoding, against the source, in one pass.

For colour model 0 the factorization's error is exact from the singular values
(:meth:`.factorize.Sketch.relative_errors`); through a non-linear colour model
(11: log luminance) it is not, so the rank-K values are rebuilt, decoded to
linear RGB and compared with the source, a block of conditions at a time, for
several K at once. The kernel is :func:`block_squared_errors`; the pass runs in
process, on one BLAS thread (float32 products, summed in block order), so the
errors are the same bytes at any thread count.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .factorize import BlockReader, one_blas_thread


def block_squared_errors(
    a: np.ndarray,
    u_rows: list[np.ndarray],
    sxv: list[np.ndarray],
    ks: list[tuple[int, ...]],
    decode: Callable[[np.ndarray], np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """One block's squared errors per K and channel, and its squared norm per channel.

    Parameters
    ----------
    a : (b, P, C) float32, the source's linear values of the block
    u_rows : C arrays (b, >= K_c) float32, the block's rows of U
    sxv : C arrays (P, >= K_c) float32, S*V as the file holds it
    ks : the candidates: each one K per channel to rebuild with
    decode : (b, P, C) float32 factor products -> linear values (may work in place)

    Returns
    -------
    err2 : (len(ks), C) float64; norm2 : (C,) float64
    """
    a64 = a.astype(np.float64)
    norm2 = np.einsum("bpc,bpc->c", a64, a64)
    err2 = np.empty((len(ks), a.shape[-1]))
    raw = np.empty(a.shape, np.float32)
    for i, kc in enumerate(ks):
        for c, k in enumerate(kc):
            raw[:, :, c] = u_rows[c][:, :k] @ sxv[c][:, :k].T
        d = decode(raw).astype(np.float64) - a64
        err2[i] = np.einsum("bpc,bpc->c", d, d)
    return err2, norm2


def decoded_errors(
    read: BlockReader,
    n: int,
    u: list[np.ndarray],
    sxv: list[np.ndarray],
    ks: list[tuple[int, ...]],
    decode: Callable[[np.ndarray], np.ndarray],
    *,
    block: int = 16,
) -> np.ndarray:
    """(len(ks), C) float64: per channel ``||x - decode(U_K SxV_K^T)|| / ||x||``, every condition.

    Parameters
    ----------
    read : the source, blocks of (b, H, W, C) float32 linear values
    u : C arrays (n, >= K_c), U in the source's row order
    sxv : C arrays (H * W, >= K_c), S*V (e.g. rounded to the file's scalars)
    decode : as :func:`block_squared_errors`
    """
    u32 = [np.asarray(x, np.float32) for x in u]
    s32 = [np.ascontiguousarray(x, dtype=np.float32) for x in sxv]
    err2 = np.zeros((len(ks), len(u)))
    norm2 = np.zeros(len(u))
    with one_blas_thread():
        for start in range(0, n, block):
            stop = min(n, start + block)
            a = np.asarray(read(start, stop), np.float32)
            a = a.reshape(stop - start, -1, a.shape[-1])
            e, s = block_squared_errors(a, [x[start:stop] for x in u32], s32, ks, decode)
            err2 += e
            norm2 += s
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norm2 > 0, np.sqrt(err2 / norm2), 0.0)
