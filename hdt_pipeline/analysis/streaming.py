"""One streaming pass over a store: interpolation residuals of every condition.

The texels are read tile by tile (:func:`read_tile`: the texels of a tile
under *all* conditions, the tile aligned with the store's 64 x 64 inner
chunks, read shard by shard into a reused buffer), optionally box-filtered
down to the ranking resolution, and handed to the numba kernel, which
accumulates each condition's residual against its interpolation while the
whole tile is in memory. The next tile is read in a background thread while
the kernel runs.
"""

from __future__ import annotations

import dataclasses
import math
import mmap
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..progress import ProgressFn, report
from ..store import INNER_TILE, SHARD_CONDITIONS, Store
from . import _kernels
from .interpolation import Support


@dataclasses.dataclass(frozen=True)
class Residuals:
    """What one pass measured.

    Attributes
    ----------
    sad : (n,) float64, sum over texels and channels of |x - interpolated|
    sq : (n,) float64, sum of squared residuals
    energy : float, sum of x^2 over every texel, channel and condition
    energies : (n,) float64, sum of x^2 of each condition
    values : int, texel values per condition (texels x channels at the pass's resolution)
    texels : (n, Hr, Wr, C) float32 at the pass's resolution, if collected
    coarse : (n, Hc, Wc, C) float32 box-filtered by ``coarse_factor``, if asked for
    seconds : float, wall time of the pass
    """

    sad: np.ndarray
    sq: np.ndarray
    energy: float
    energies: np.ndarray
    values: int
    texels: np.ndarray | None
    coarse: np.ndarray | None
    seconds: float


def large_buffer(count: int, dtype: type = np.float32) -> np.ndarray:
    """A zeroed 1-D array backed by anonymous memory advised for huge pages.

    Touching fresh memory page by page costs more than the reads themselves on
    some machines; huge pages cut that several times. Falls back to numpy.
    """
    nbytes = max(int(count) * np.dtype(dtype).itemsize, 1)
    try:
        buf = mmap.mmap(-1, nbytes)
        if hasattr(mmap, "MADV_HUGEPAGE"):
            buf.madvise(mmap.MADV_HUGEPAGE)
    except (OSError, ValueError):
        return np.zeros(count, dtype)
    return np.frombuffer(buf, dtype=dtype, count=count)


def downsample(block: np.ndarray, factor: int, out: np.ndarray | None = None) -> np.ndarray:
    """Box filter: (n, h, w, C) float32 -> (n, h/factor, w/factor, C) float32 (into ``out``)."""
    if factor == 1:
        return block
    n, h, w, c = block.shape
    if out is None:
        out = np.empty((n, h // factor, w // factor, c), np.float32)
    _kernels.box_filter(block, factor, out)
    return out


def blocks(height: int, width: int, factor: int) -> list[tuple[slice, slice]]:
    """Texel tiles covering the image, chunk-aligned, each a multiple of ``factor``."""
    step = factor * math.ceil(INNER_TILE / factor)
    return [
        (slice(r, min(r + step, height)), slice(c, min(c + step, width)))
        for r in range(0, height, step)
        for c in range(0, width, step)
    ]


def read_tile(store: Store, rows: slice, cols: slice, flat: np.ndarray) -> np.ndarray:
    """A tile of texels under every condition, read shard by shard into ``flat``.

    Same values as :func:`hdt_pipeline.store.read_block`, without one huge
    selection and its fresh float32 copy: each shard's part arrives as a small
    float16 piece and is converted into the reused buffer.

    Returns
    -------
    (n, h, w, C) float32, a C-contiguous view of ``flat``.
    """
    arr = store.texels()
    h = rows.stop - rows.start
    w = cols.stop - cols.start
    n = store.n
    out = flat[: n * h * w * store.shape[2]].reshape(n, h, w, store.shape[2])
    whole = (h, w) == store.shape[:2]  # whole shards: one read each, no partial reads
    for s in range(0, n, SHARD_CONDITIONS):
        part = slice(s, s + SHARD_CONDITIONS)
        out[part] = arr[part] if whole else arr[part, rows, cols, :]
    return out


def stream_residuals(
    store: Store,
    support: Support,
    factor: int = 1,
    collect: bool = False,
    coarse_factor: int | None = None,
    progress: ProgressFn | None = None,
) -> Residuals:
    """Residual of every condition against its support, over all texels, in one pass.

    Parameters
    ----------
    store : the opened store
    support : interpolation supports of the conditions (empty = residual 0)
    factor : box-filter factor of the ranking resolution (divides H and W)
    collect : also return every condition's texels at that resolution
    coarse_factor : also return every condition's texels box-filtered by this
        factor of the full resolution (a multiple of ``factor`` dividing H and W)

    Returns
    -------
    :class:`Residuals`
    """
    t0 = time.perf_counter()
    h, w, c = store.shape
    n = store.n
    sad = np.zeros(n, np.float64)
    sq = np.zeros(n, np.float64)
    energy = np.zeros(n, np.float64)
    tiles = blocks(h, w, coarse_factor or factor)
    th, tw = tiles[0][0].stop, tiles[0][1].stop
    size = n * th * tw * c
    buffers = [large_buffer(size) for _ in range(min(2, len(tiles)))]
    small_buf = large_buffer(size // factor**2) if factor > 1 else None
    kept = None
    if collect:
        kept = large_buffer(n * (h // factor) * (w // factor) * c).reshape(
            n, h // factor, w // factor, c
        )
    coarse = None
    if coarse_factor is not None:
        cf = coarse_factor // factor
        coarse = large_buffer(n * (h // coarse_factor) * (w // coarse_factor) * c).reshape(
            n, h // coarse_factor, w // coarse_factor, c
        )
    with ThreadPoolExecutor(max_workers=1) as pool:
        pending = pool.submit(read_tile, store, *tiles[0], buffers[0])
        for i, (rows, cols) in enumerate(tiles):
            block = pending.result()
            if i + 1 < len(tiles):
                nxt = buffers[(i + 1) % len(buffers)]
                pending = pool.submit(read_tile, store, *tiles[i + 1], nxt)
            if small_buf is not None:
                _, bh, bw, _ = block.shape
                out = small_buf[: block.size // factor**2].reshape(n, bh // factor, bw // factor, c)
                block = downsample(block, factor, out)
            flat = block.reshape(n, -1)
            _kernels.residual_sums(
                flat, support.indptr, support.nbr, support.weight, sad, sq, energy
            )
            if kept is not None:
                r0, c0 = rows.start // factor, cols.start // factor
                kept[:, r0 : r0 + block.shape[1], c0 : c0 + block.shape[2]] = block
            if coarse is not None:
                small = downsample(block, cf)
                r0, c0 = rows.start // coarse_factor, cols.start // coarse_factor
                coarse[:, r0 : r0 + small.shape[1], c0 : c0 + small.shape[2]] = small
            report(progress, i + 1, len(tiles), "texel blocks")
    return Residuals(
        sad=sad,
        sq=sq,
        energy=float(energy.sum()),
        energies=energy,
        values=(h // factor) * (w // factor) * c,
        texels=kept,
        coarse=coarse,
        seconds=time.perf_counter() - t0,
    )
