"""The shard encoder and decoder of ``texels`` and their direct I/O (private to the store package).

The writer hands conditions to :func:`write_shard` laid out inner tile by inner
tile (:func:`tile_block`, done by the thread that decoded them), kept uncopied;
:func:`shard_pieces` describes the file zarr would write for the shard, byte for
byte, as views of those tiles, and :func:`_write_pieces` writes it past the page
cache (O_DIRECT where available, ``writev`` of the pieces where they lie).

:func:`read_shard_rows` reads some conditions of one such file back through its
index, one ``pread`` per inner chunk: what zarr's sharding codec reads, without
its per-chunk event-loop round trips (392 scattered conditions of a 3,025 x
128 x 128 store: 0.07 s against zarr's 0.5 s, the same values).
"""

from __future__ import annotations

import dataclasses
import errno
import mmap
import os
from pathlib import Path

import google_crc32c
import numpy as np

from .layout import SHARD_CONDITIONS

_NO_CHUNK = np.uint64(2**64 - 1)


def _morton_order(grid: tuple[int, ...]) -> list[tuple[int, ...]]:
    """Inner-chunk coordinates of a shard in the order zarr stores them.

    The sharding codec's compressed Morton order: coordinate bits interleaved
    dimension by dimension, least significant first, a dimension dropping out
    once its bits are used up; coordinates sorted by that code.
    """
    coords = np.stack(
        [g.ravel() for g in np.meshgrid(*[np.arange(c) for c in grid], indexing="ij")], axis=1
    )
    bits = [(c - 1).bit_length() for c in grid]
    code = np.zeros(len(coords), np.int64)
    out_bit = 0
    for bit in range(max(bits, default=0)):
        for dim, width in enumerate(bits):
            if bit < width:
                code |= ((coords[:, dim] >> bit) & 1) << out_bit
                out_bit += 1
    return [tuple(int(v) for v in row) for row in coords[np.argsort(code, kind="stable")]]


#: O_DIRECT writes need buffer address, length and file offset in multiples of this.
_DIRECT_ALIGN = 4096


def shard_nbytes(shape: tuple[int, ...], chunks: tuple[int, ...], itemsize: int) -> int:
    """Largest file :func:`shard_pieces` describes for a shard of ``shape``."""
    n_chunks = int(np.prod([s // c for s, c in zip(shape, chunks, strict=True)]))
    return int(np.prod(shape)) * itemsize + 16 * n_chunks + 4


def aligned_empty(shape: tuple[int, ...], dtype) -> np.ndarray:
    """An uninitialised C-contiguous array whose data starts on a ``_DIRECT_ALIGN`` boundary."""
    dtype = np.dtype(dtype)
    n = int(np.prod(shape)) * dtype.itemsize
    raw = np.empty(n + _DIRECT_ALIGN, np.uint8)
    off = -raw.ctypes.data % _DIRECT_ALIGN
    return raw[off : off + n].view(dtype).reshape(shape)


@dataclasses.dataclass(frozen=True)
class Tiles:
    """Conditions laid out inner tile by inner tile (:func:`tile_block`), as shards take them.

    Attributes
    ----------
    data : (gy, gx, k, th, tw, C) little-endian store dtype; +0 past the image's
        edges; its first byte on a ``_DIRECT_ALIGN`` boundary
    nonzero : (gy, gx, k) bool, the condition's tile holds a non-zero bit
    """

    data: np.ndarray
    nonzero: np.ndarray

    @property
    def conditions(self) -> int:
        return self.data.shape[2]

    def take(self, start: int, stop: int) -> Tiles:
        """Conditions start..stop of these, as views."""
        return Tiles(self.data[:, :, start:stop], self.nonzero[:, :, start:stop])


def tile_block(block: np.ndarray, tile: tuple[int, int], dtype: str) -> Tiles:
    """Conditions laid out inner tile by inner tile, as :func:`shard_pieces` takes them.

    Parameters
    ----------
    block : (k, H, W, C) texels
    tile : (th, tw), the inner chunk's image extent (``StoreWriter.chunks[1:3]``)
    dtype : the store's dtype

    Returns
    -------
    :class:`Tiles` with ``gy = ceil(H / th)``, ``gx = ceil(W / tw)``. One inner
    chunk's conditions are then contiguous runs that a shard's file is written
    from directly; the layout, and which tiles are empty, are worked out by
    the thread that decoded the texels, while they are in its cache.
    """
    k, h, w, c = block.shape
    th, tw = tile
    gy, gx = -(-h // th), -(-w // tw)
    out = aligned_empty((gy, gx, k, th, tw, c), np.dtype(dtype).newbyteorder("<"))
    for yi in range(gy):
        for xi in range(gx):
            y0, x0 = yi * th, xi * tw
            hh, ww = min(th, h - y0), min(tw, w - x0)
            if (hh, ww) != (th, tw):
                out[yi, xi] = 0
            out[yi, xi, :, :hh, :ww] = block[:, y0 : y0 + hh, x0 : x0 + ww]
    bits = out.view(f"u{out.itemsize}").reshape(gy, gx, k, -1)
    return Tiles(out, bits.any(axis=3))


def shard_pieces(
    parts: list[Tiles], chunks: tuple[int, ...]
) -> tuple[list[np.ndarray], bytes] | None:
    """The file zarr writes for one shard of an uncompressed ``sharding_indexed`` array, in pieces.

    ``parts`` hold consecutive conditions from the shard's first; conditions
    past the last part (the array's end) hold +0. The file is the inner chunks
    that hold any non-zero bit, in Morton order, little-endian, then the index
    (offset, length) uint64 per chunk (absent: 2**64 - 1) and its CRC-32C:
    zarr's layout with ``write_empty_chunks=False``, byte for byte.
    ``chunks``: the inner chunk (conditions, th, tw, C).

    Returns
    -------
    (pieces, trailer): the chunks' bytes as (n,) uint8 views of the parts (and
    zeros for absent conditions) in file order, then the index and its
    CRC-32C; None when every chunk is empty (zarr writes no file).
    """
    gy, gx = parts[0].data.shape[:2]
    grid = (SHARD_CONDITIONS // chunks[0], gy, gx, 1)
    per_condition = int(np.prod(chunks[1:])) * parts[0].data.itemsize
    starts = np.cumsum([0] + [p.conditions for p in parts])
    index = np.full((*grid, 2), _NO_CHUNK, dtype="<u8")
    pieces: list[np.ndarray] = []
    end = 0
    for ci, yi, xi, zi in _morton_order(grid):
        first, last = ci * chunks[0], (ci + 1) * chunks[0]
        run, nonzero = [], False
        for part, s0 in zip(parts, starts[:-1], strict=True):
            a, b = max(first, s0), min(last, s0 + part.conditions)
            if a < b:
                run.append(part.data[yi, xi, a - s0 : b - s0].reshape(-1).view(np.uint8))
                nonzero = nonzero or bool(part.nonzero[yi, xi, a - s0 : b - s0].any())
        if not nonzero:
            continue
        missing = last - max(first, int(starts[-1]))
        if missing > 0:
            zeros = aligned_empty((missing * per_condition,), np.uint8)
            zeros.fill(0)
            run.append(zeros)
        pieces += run
        index[ci, yi, xi, zi] = (end, chunks[0] * per_condition)
        end += chunks[0] * per_condition
    if end == 0:
        return None
    raw = index.tobytes()
    return pieces, raw + google_crc32c.value(raw).to_bytes(4, "little")


def _index(fd: int, size: int, grid: tuple[int, ...]) -> np.ndarray:
    """A shard file's index: (*grid, 2) uint64 (offset, length) per inner chunk, from its end
    (before the index's 4-byte CRC-32C, which the file's own checksum covers)."""
    nbytes = 16 * int(np.prod(grid))
    raw = os.pread(fd, nbytes, size - nbytes - 4)
    return np.frombuffer(raw, "<u8").reshape(*grid, 2)


def read_shard_rows(
    path: Path, local: np.ndarray, chunks: tuple[int, ...], dtype: str, out: np.ndarray, rows
) -> None:
    """Conditions ``local`` of one shard file into ``out[rows]``, read through its index.

    Parameters
    ----------
    path : the shard file (uncompressed ``sharding_indexed``, index at the end:
        the layout :func:`shard_pieces` writes and zarr reads)
    local : (k,) int64, conditions within the shard, in [0, SHARD_CONDITIONS)
    chunks : the inner chunk (conditions, th, tw, C)
    dtype : the store's dtype (little-endian on disk)
    out : (m, H, W, C) float32 (or float16), written at ``rows`` ((k,) int64 into its first axis)
    """
    kc, th, tw, _ = chunks
    h, w = out.shape[1:3]
    grid = (SHARD_CONDITIONS // kc, -(-h // th), -(-w // tw), 1)
    disk = np.dtype(dtype).newbyteorder("<")
    fd = os.open(path, os.O_RDONLY)
    try:
        index = _index(fd, os.fstat(fd).st_size, grid)
        group = local // kc
        for g in np.unique(group):
            sel = group == g
            dst, within = rows[sel], local[sel] - g * kc
            for yi in range(grid[1]):
                for xi in range(grid[2]):
                    y0, x0 = yi * th, xi * tw
                    ys, xs = slice(y0, min(h, y0 + th)), slice(x0, min(w, x0 + tw))
                    offset, length = index[g, yi, xi, 0]
                    if offset == _NO_CHUNK:  # not written: every texel +0
                        out[dst, ys, xs] = 0.0
                        continue
                    raw = os.pread(fd, int(length), int(offset))
                    chunk = np.frombuffer(raw, disk).reshape(chunks)
                    out[dst, ys, xs] = chunk[within, : ys.stop - y0, : xs.stop - x0]
    finally:
        os.close(fd)


def _write_pieces(
    path: Path, pieces: list[np.ndarray], trailer: bytes, staging: np.ndarray | None
) -> None:
    """Write a new file of the pieces' bytes then the trailer's, past the page cache if possible.

    Written once and read by later stages, the shards gain nothing from the
    page cache, and filling it with fresh pages costs more CPU than writing
    them: with O_DIRECT the pieces go to the disk from where they lie when
    their addresses and lengths are multiples of ``_DIRECT_ALIGN`` (the
    trailer padded to that, the file cut back after); otherwise they are
    gathered into ``staging`` (aligned, at least :func:`shard_nbytes` rounded
    up to ``_DIRECT_ALIGN``; None: a new buffer) first. Without O_DIRECT (other
    systems, or a file system that refuses it: EINVAL) the bytes go through
    the page cache.
    """
    size = sum(p.size for p in pieces) + len(trailer)
    direct = getattr(os, "O_DIRECT", 0)
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC
    if direct:
        room = -(-size // _DIRECT_ALIGN) * _DIRECT_ALIGN
        start = 0  # where the trailer goes in ``tail``
        if all(p.ctypes.data % _DIRECT_ALIGN == 0 == p.size % _DIRECT_ALIGN for p in pieces):
            tail = aligned_empty((room - size + len(trailer),), np.uint8)
            views = [*pieces, tail]
        else:
            tail = staging[:room] if staging is not None else aligned_empty((room,), np.uint8)
            views = [tail]
            for p in pieces:
                tail[start : start + p.size] = p
                start += p.size
        tail[start : start + len(trailer)] = np.frombuffer(trailer, np.uint8)
        tail[start + len(trailer) :] = 0
        try:
            fd = os.open(path, flags | direct, 0o644)
            try:
                _write_all(fd, [memoryview(v) for v in views])
                os.ftruncate(fd, size)
                return
            finally:
                os.close(fd)
        except OSError as exc:
            if exc.errno != errno.EINVAL:
                raise
    fd = os.open(path, flags, 0o644)
    try:
        _write_all(fd, [memoryview(p) for p in pieces] + [memoryview(trailer)])
    finally:
        os.close(fd)


def _write_all(fd: int, views: list[memoryview]) -> None:
    """Write every view in order (``writev`` in groups of at most IOV_MAX; short writes resumed)."""
    views = [v.cast("B") for v in views if v.nbytes]
    limit = os.sysconf("SC_IOV_MAX") if hasattr(os, "sysconf") else 1024
    while views:
        done = os.writev(fd, views[:limit])
        while views and done >= views[0].nbytes:
            done -= views[0].nbytes
            views.pop(0)
        if done:
            views[0] = views[0][done:]


def staging_buffer(
    shards: tuple[int, ...], chunks: tuple[int, ...], itemsize: int
) -> np.ndarray | None:
    """A buffer :func:`write_shard` gathers pieces into, reused for every shard; None if needless.

    Inner chunks whose byte length is a multiple of ``_DIRECT_ALIGN`` go to the
    disk from the tiles themselves; others are gathered first, into pages
    mapped once (fresh pages for every shard would cost more than the copy).

    Returns
    -------
    (m,) uint8 on a ``_DIRECT_ALIGN`` boundary, m >= :func:`shard_nbytes`; or None.
    """
    if int(np.prod(chunks[1:])) * itemsize % _DIRECT_ALIGN == 0:
        return None
    room = -(-shard_nbytes(shards, chunks, itemsize) // _DIRECT_ALIGN)
    return np.frombuffer(mmap.mmap(-1, room * _DIRECT_ALIGN), np.uint8)


def write_shard(
    path: Path,
    parts: list[Tiles],
    chunks: tuple[int, ...],
    staging: np.ndarray | None,
    make_folder: bool = True,
) -> str | None:
    """Write one shard's file from its conditions' tiles (in order from the shard's first).

    ``make_folder=False``: the file's folder must exist (a task of another
    process writing into a temporary store fails, writing nothing, once the
    store's writer has removed it).

    Returns
    -------
    The file's checksum (``"crc32c:<8 hex>"``, computed from the bytes written,
    not by reading them back), or None when every chunk is empty (no file).
    """
    found = shard_pieces(parts, chunks)
    if found is None:
        return None
    pieces, trailer = found
    crc = 0
    for piece in pieces:
        crc = google_crc32c.extend(crc, piece)
    crc = google_crc32c.extend(crc, trailer)
    if make_folder:
        path.parent.mkdir(parents=True, exist_ok=True)
    _write_pieces(path, pieces, trailer, staging)
    return f"crc32c:{crc:08x}"
