"""One streaming pass over a store: interpolation residuals of every condition.

The texels are read tile by tile (:func:`read_tile`: the texels of a tile
under *all* conditions, the tile aligned with the store's 64 x 64 inner
chunks, read shard by shard into a reused buffer; a float16 store's texels
stay float16, :func:`~hdt_pipeline.halfbits.texel_dtype`), optionally box-filtered
down to the ranking resolution, and handed to the numba kernel, which
accumulates each condition's residual against its interpolation while the
whole tile is in memory. The next tile is read in a background thread while
the kernel runs.
"""

from __future__ import annotations

import dataclasses
import math
import mmap
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..compute import current
from ..halfbits import kernel_view, texel_dtype
from ..progress import ProgressFn, report
from ..store import INNER_TILE, SHARD_CONDITIONS, Store, open_store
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
    texels : (n, Hr, Wr, C) at the pass's resolution, if collected: float32, or
        float16 as stored (a float16 store at full resolution,
        :func:`~hdt_pipeline.halfbits.texel_dtype`)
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
    """Box filter: (n, h, w, C) float32 or float16 -> (n, h/factor, w/factor, C) float32
    (into ``out``); ``factor`` 1 returns ``block`` itself."""
    if factor == 1:
        return block
    n, h, w, c = block.shape
    if out is None:
        out = np.empty((n, h // factor, w // factor, c), np.float32)
    _kernels.box_filter(kernel_view(block), factor, out)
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
    selection and its fresh copy: each shard's part arrives as a small piece
    and is copied (converted, if ``flat`` is float32 and the store float16)
    into the reused buffer.

    Returns
    -------
    (n, h, w, C) of ``flat``'s dtype, a C-contiguous view of ``flat``.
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


def _block_sums(
    block: np.ndarray,
    support: Support,
    factor: int,
    small_buf: np.ndarray | None,
    sums: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> np.ndarray:
    """Add one tile's residuals into ``sums`` (sad, sq, energy: (n,) float64).

    ``block`` (n, h, w, C) float32 or float16 is first box-filtered by ``factor``
    (into ``small_buf`` if given); returns the block at the pass's resolution.
    """
    n, bh, bw, c = block.shape
    if factor > 1:
        out = None
        if small_buf is not None:
            out = small_buf[: block.size // factor**2].reshape(n, bh // factor, bw // factor, c)
        block = downsample(block, factor, out)
    _kernels.residual_sums(
        kernel_view(block.reshape(n, -1)), support.indptr, support.nbr, support.weight, *sums
    )
    return block


@dataclasses.dataclass(frozen=True)
class _RemoteBlock:
    """The pass over one tile as a Dask task: it opens the store by path on its worker.

    Returns the tile's (sad, sq, energy) from zero, which the client adds in
    tile order: the kernel adds one total per tile, so the sums are the
    in-process pass's to the bit. With ``collect`` / ``coarse`` it also
    returns the tile at the pass's resolution / box-filtered by ``cf``.
    """

    path: str
    support: Support
    factor: int
    collect: bool
    cf: int | None

    def __call__(self, tile: tuple[slice, slice]):
        store = _worker_store(self.path)
        rows, cols = tile
        n, c = store.n, store.shape[2]
        size = n * (rows.stop - rows.start) * (cols.stop - cols.start) * c
        flat = np.empty(size, texel_dtype(store.dtype))
        block = read_tile(store, rows, cols, flat)
        sums = (np.zeros(n), np.zeros(n), np.zeros(n))
        block = _block_sums(block, self.support, self.factor, None, sums)
        kept = block if self.collect else None
        small = downsample(block, self.cf) if self.cf is not None else None
        return sums, kept, small


#: Stores a worker process holds open: (path, texels' mtime) -> Store (shards verified once).
_OPEN: dict[tuple[str, int], Store] = {}
_OPEN_LOCK = threading.Lock()
_OPEN_MAX = 4


def _worker_store(path: str) -> Store:
    key = (path, os.stat(os.path.join(path, "zarr.json")).st_mtime_ns)
    with _OPEN_LOCK:
        if key not in _OPEN:
            if len(_OPEN) >= _OPEN_MAX:
                _OPEN.pop(next(iter(_OPEN)))
            _OPEN[key] = open_store(path)
        return _OPEN[key]


def stream_residuals(
    store: Store,
    support: Support,
    factor: int = 1,
    collect: bool = False,
    coarse_factor: int | None = None,
    progress: ProgressFn | None = None,
) -> Residuals:
    """Residual of every condition against its support, over all texels, in one pass.

    The tiles are the blocks of the engine (:func:`hdt_pipeline.compute.current`):
    in process, one pass with the next tile read in a thread; on Dask, one task
    per tile (:class:`_RemoteBlock`), at most ``2 * workers`` tiles in flight,
    reduced here in tile order. The same sums either way.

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
    sums = (np.zeros(n, np.float64), np.zeros(n, np.float64), np.zeros(n, np.float64))
    tiles = blocks(h, w, coarse_factor or factor)
    kept = None
    if collect:
        dtype = texel_dtype(store.dtype) if factor == 1 else np.float32
        kept = large_buffer(n * (h // factor) * (w // factor) * c, dtype).reshape(
            n, h // factor, w // factor, c
        )
    coarse = cf = None
    if coarse_factor is not None:
        cf = coarse_factor // factor
        coarse = large_buffer(n * (h // coarse_factor) * (w // coarse_factor) * c).reshape(
            n, h // coarse_factor, w // coarse_factor, c
        )
    engine = current()
    if engine.local:
        results = _local_pass(store, support, factor, tiles, sums, collect, cf)
    else:
        task = _RemoteBlock(str(store.path), support, factor, collect, cf)
        results = _reduced(engine.map(task, tiles), sums)
    for i, ((rows, cols), (block, small)) in enumerate(zip(tiles, results, strict=True)):
        if kept is not None:
            r0, c0 = rows.start // factor, cols.start // factor
            kept[:, r0 : r0 + block.shape[1], c0 : c0 + block.shape[2]] = block
        if coarse is not None:
            r0, c0 = rows.start // coarse_factor, cols.start // coarse_factor
            coarse[:, r0 : r0 + small.shape[1], c0 : c0 + small.shape[2]] = small
        report(progress, i + 1, len(tiles), "texel blocks")
    sad, sq, energy = sums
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


def _reduced(results, sums):
    """Add each task's sums into ``sums`` in tile order; yield its (block, small)."""
    for part, block, small in results:
        for total, p in zip(sums, part, strict=True):
            total += p
        yield block, small


def _local_pass(store, support, factor, tiles, sums, collect, cf):
    """The in-process pass: tile i+1 read in a thread while the kernel runs on tile i.

    Yields (block at the pass's resolution or None, block filtered by ``cf`` or None);
    the two read buffers and the filter's buffer are reused, so memory is three tiles.
    """
    n, c = store.n, store.shape[2]
    th, tw = tiles[0][0].stop, tiles[0][1].stop
    size = n * th * tw * c
    buffers = [large_buffer(size, texel_dtype(store.dtype)) for _ in range(min(2, len(tiles)))]
    small_buf = large_buffer(size // factor**2) if factor > 1 else None
    with ThreadPoolExecutor(max_workers=1) as pool:
        pending = pool.submit(read_tile, store, *tiles[0], buffers[0])
        for i in range(len(tiles)):
            block = pending.result()
            if i + 1 < len(tiles):
                nxt = buffers[(i + 1) % len(buffers)]
                pending = pool.submit(read_tile, store, *tiles[i + 1], nxt)
            block = _block_sums(block, support, factor, small_buf, sums)
            yield (block if collect else None), (downsample(block, cf) if cf else None)
