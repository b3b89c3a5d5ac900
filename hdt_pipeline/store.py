"""The ``.hdt`` store: a zarr 3 directory group holding a measured BTF and what
the stages derive from it.

Layout
------
``STORE.hdt/``
    ``zarr.json``          root group; attributes validated by ``schemas/store.schema.json``
    ``texels``             ``[n_conditions, H, W, C]`` float16 (default) or float32,
                           scene-linear in the working colour space, row 0 = top row
    ``conditions``         ``[n_conditions, 4]`` float64 radians
                           ``(theta_view, phi_view, theta_light, phi_light)``
    ``analysis/``          written by ``hdt analyze``
    ``synthesis/NAME/``    written by ``hdt synthesize``

Chunking
--------
``texels`` is sharded: each shard file holds ``SHARD_CONDITIONS`` (128) whole
conditions, split into inner chunks of ``(16, 64, 64, C)``. One condition then
reads the 64 x 64 tiles of its 16-condition inner chunks (a few ms at 128 px)
and a block of texels across all conditions reads one inner chunk per 16
conditions, never a whole image; a store of 16,129 conditions is 127 files.
``hdt bench store`` compares this layout with the alternatives in one run (see
BENCHMARKS.md). Shards are written by a background thread while the caller
decodes the next ones (double buffering); ``StoreWriter(encode_shards=True)``
(ingest) encodes each shard's file itself, byte for byte as zarr would, and
writes it past the page cache (O_DIRECT where available). Its callers hand it
conditions already laid out tile by tile (:func:`tile_block`, done by the
thread that decoded them), which it keeps uncopied and writes the shard's
file from (with O_DIRECT straight from them when their sizes allow). No
compression: half floats of measured data barely compress and decoding would
cost more than the I/O it saves.

Precision
---------
numba cannot take float16 arrays, so every reader here returns float32: the
store keeps half floats on disk (half the bytes; bit-exact for half EXR
captures) and decodes per chunk with numpy on read.

Atomicity
---------
Every write goes to a hidden temporary sibling which is renamed into place
when complete; the previous version is moved aside first and deleted after. A
process killed at any point leaves the previous valid version or none (plus a
hidden temporary that the next write removes), never half of one. Each group
records a CRC-32C checksum of every file it owns in its ``checksums`` attribute;
:func:`check_store` verifies them.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import mmap
import os
import warnings
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import google_crc32c
import numpy as np
import zarr

from . import __version__, atomic
from .errors import StoreError
from .grids import Grid, grid_from_conditions
from .hashing import file_checksum
from .schemas import schema_findings, validate

FORMAT = "hdt.store/1"
SHARD_CONDITIONS = 128
INNER_CONDITIONS = 16
INNER_TILE = 64
DTYPES = ("float16", "float32")


# --------------------------------------------------------------------------- checksums
def _group_files(group_dir: Path) -> list[Path]:
    """Files a group owns: its arrays' files, not its own zarr.json nor sub-groups."""
    out = []
    for child in sorted(group_dir.iterdir()):
        if child.name.startswith("."):
            continue
        meta = child / "zarr.json"
        if child.is_dir() and meta.exists():
            if _is_group(meta):
                continue
            out.extend(sorted(p for p in child.rglob("*") if p.is_file()))
    return out


def _checksums(group_dir: Path, known: dict[str, str] | None = None) -> dict[str, str]:
    """CRC-32C of every file the group owns; ``known`` ones (by relative path) are not re-read."""
    known = known or {}
    rels = [str(p.relative_to(group_dir)) for p in _group_files(group_dir)]
    return {r: known.get(r) or file_checksum(group_dir / r) for r in rels}


# --------------------------------------------------------------------------- reading
@dataclasses.dataclass(frozen=True)
class Store:
    """Metadata of an opened store; the texels stay on disk until read.

    Attributes
    ----------
    path : Path
    conditions : (n, 4) float64 radians
    shape : (H, W, C) of one condition
    dtype : str, on-disk dtype of ``texels``
    attrs : dict, the root attributes (format, colour spaces, provenance ...)
    """

    path: Path
    conditions: np.ndarray
    shape: tuple[int, int, int]
    dtype: str
    attrs: dict

    @property
    def n(self) -> int:
        return int(self.conditions.shape[0])

    @property
    def grid(self) -> Grid:
        return grid_from_conditions(self.conditions, name=self.attrs.get("grid", "store"))

    def texels(self) -> zarr.Array:
        """The lazy on-disk ``texels`` array (for callers that slice it themselves)."""
        return zarr.open_array(store=str(self.path / "texels"), mode="r")


def open_store(path: str | Path) -> Store:
    """Open a store read-only, validating its root attributes.

    Raises
    ------
    StoreError : missing, not a store, or metadata that fails ``schemas/store.schema.json``.
    """
    path = Path(path)
    if not (path / "zarr.json").is_file():
        raise StoreError(str(path), "not an hdt store (no zarr.json); run `hdt ingest` first")
    try:
        root = zarr.open_group(store=str(path), mode="r")
        attrs = dict(root.attrs)
        validate(attrs, "store", path)
        conditions = np.asarray(root["conditions"][:], dtype=np.float64)
        tex = root["texels"]
    except StoreError:
        raise
    except (KeyError, ValueError, OSError) as exc:
        raise StoreError(str(path), f"store is incomplete or unreadable: {exc}") from None
    return Store(
        path=path,
        conditions=conditions,
        shape=tuple(int(s) for s in tex.shape[1:]),
        dtype=str(tex.dtype),
        attrs=attrs,
    )


def read_conditions(store: Store, index: np.ndarray | list[int] | int) -> np.ndarray:
    """Texels of some conditions (any order, repeats allowed).

    The conditions are read per inner chunk of ``INNER_CONDITIONS``: one
    contiguous slice from the first to the last wanted condition of each chunk
    touched (zarr's fast path; an orthogonal selection is 4-40x slower here).

    Returns
    -------
    (k, H, W, C) float32, or (H, W, C) for a scalar index.
    """
    arr = store.texels()
    if np.isscalar(index):
        return np.asarray(arr[int(index)], dtype=np.float32)
    idx = np.asarray(index, dtype=np.int64).reshape(-1)
    out = np.empty((idx.size, *store.shape), np.float32)
    if idx.size == 0:
        return out
    if idx.min() < 0 or idx.max() >= store.n:
        raise StoreError(str(store.path), f"condition index out of range [0, {store.n})")
    per_chunk = int(store.attrs["chunking"]["chunks"][0])
    chunk_of = idx // per_chunk
    for c in np.unique(chunk_of):
        rows = np.flatnonzero(chunk_of == c)
        lo, hi = int(idx[rows].min()), int(idx[rows].max())
        block = np.asarray(arr[lo : hi + 1])
        out[rows] = block[idx[rows] - lo]
    return out


def read_block(store: Store, rows: slice, cols: slice) -> np.ndarray:
    """A block of texels under every condition: (n, h, w, C) float32."""
    return np.asarray(store.texels()[:, rows, cols, :], dtype=np.float32)


def iter_conditions(
    store: Store, batch: int = SHARD_CONDITIONS
) -> Iterator[tuple[int, np.ndarray]]:
    """Stream the texels shard by shard: yields ``(start, (k, H, W, C) float32)``."""
    arr = store.texels()
    for start in range(0, store.n, batch):
        yield start, np.asarray(arr[start : start + batch], dtype=np.float32)


# --------------------------------------------------------------------------- writing
def _inner_tile(n: int) -> int:
    """Inner-chunk extent along an image axis of ``n`` texels: ``ceil(n / k)`` for
    ``k = ceil(n / INNER_TILE)`` equal tiles, so the shard (a whole number of
    tiles) pads fewer than ``k`` texels (72 -> 2 x 36, 127 -> 2 x 64)."""
    k = -(-n // INNER_TILE)
    return -(-n // k)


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


class StoreWriter:
    """Create a store through a temporary sibling; :meth:`commit` renames it into place.

    Use as a context manager: leaving the block without :meth:`commit` (an
    exception) removes the temporary and leaves any previous store untouched.

    Parameters
    ----------
    path : target ``STORE.hdt``
    conditions : (n, 4) float radians
    shape : (H, W, C)
    attrs : root attributes other than format/image/chunking/checksums
        (``colorspace``, ``source``, ``provenance``, ``grid`` ...)
    dtype : "float16" or "float32"
    encode_shards : write each shard's file with :func:`shard_pieces` (the same
        bytes, a fraction of the CPU) instead of through zarr's codec pipeline;
        its CRC-32C is then computed from those bytes, not by re-reading the
        file. Callers may then hand over conditions already laid out by
        :func:`tile_block` with :meth:`write_tiles`, kept uncopied until their
        shard is written (a caller must not modify them after).
    """

    def __init__(
        self,
        path: str | Path,
        conditions: np.ndarray,
        shape: tuple[int, int, int],
        attrs: dict[str, Any],
        dtype: str = "float16",
        encode_shards: bool = False,
    ) -> None:
        if dtype not in DTYPES:
            raise StoreError(str(path), f"dtype must be one of {DTYPES}, got {dtype!r}")
        self.path = Path(path)
        self.conditions = np.asarray(conditions, dtype=np.float64).reshape(-1, 4)
        self.shape = tuple(int(s) for s in shape)
        self.dtype = dtype
        self.attrs = dict(attrs)
        self.n = self.conditions.shape[0]
        h, w, c = self.shape
        th, tw = _inner_tile(h), _inner_tile(w)
        self.chunks = (INNER_CONDITIONS, th, tw, c)
        self.shards = (SHARD_CONDITIONS, th * -(-h // th), tw * -(-w // tw), c)
        self.tmp: Path | None = None
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="hdt-store")
        self._pending: Future | None = None
        self._buf_start = 0
        self._filled = 0
        self._written = 0
        self._encode = encode_shards
        self._crcs: dict[str, str] = {}
        if encode_shards:
            self._parts: list[Tiles] = []  # the conditions of the shard being filled
            itemsize = np.dtype(dtype).itemsize
            self._staging = None
            if int(np.prod(self.chunks[1:])) * itemsize % _DIRECT_ALIGN:
                # pieces O_DIRECT cannot take are gathered here, reused for every
                # shard: fresh pages cost more than the copy into them
                room = -(-shard_nbytes(self.shards, self.chunks, itemsize) // _DIRECT_ALIGN)
                self._staging = np.frombuffer(mmap.mmap(-1, room * _DIRECT_ALIGN), np.uint8)
        else:
            self._buf = np.zeros((SHARD_CONDITIONS, h, w, c), dtype=dtype)
            self._spare = np.zeros_like(self._buf)

    def __enter__(self) -> StoreWriter:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = atomic.temp_sibling(self.path)
        root = zarr.open_group(store=str(self.tmp), mode="w")
        self._tex = root.create_array(
            "texels",
            shape=(self.n, *self.shape),
            dtype=self.dtype,
            chunks=self.chunks,
            shards=self.shards,
            compressors=None,
            fill_value=0.0,
            dimension_names=("condition", "y", "x", "channel"),
        )
        cond = root.create_array(
            "conditions", shape=self.conditions.shape, dtype="float64", compressors=None
        )
        cond[:] = self.conditions
        self._root = root
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self._wait()
        finally:
            self._pool.shutdown(wait=True)
            if self.tmp is not None:
                atomic.remove(self.tmp)

    def _wait(self) -> None:
        """Wait for the shard being written in the background; re-raise its error."""
        if self._pending is not None:
            pending, self._pending = self._pending, None
            pending.result()

    def write(self, start: int, block: np.ndarray) -> None:
        """Write conditions ``start .. start+k`` in order: block (k, H, W, C) float.

        Conditions must arrive in increasing order without gaps; they are
        buffered and flushed a whole shard at a time.
        """
        if start != self._written:
            raise StoreError(str(self.path), f"conditions must be written in order (got {start})")
        if np.shape(block)[1:] != self.shape:
            raise StoreError(
                str(self.path), f"blocks must be (k, *{self.shape}), got {np.shape(block)}"
            )
        if self._encode:
            self.write_tiles(start, tile_block(np.asarray(block), self.chunks[1:3], self.dtype))
            return
        block = np.asarray(block)
        k = block.shape[0]
        pos = 0
        while pos < k:
            take = min(SHARD_CONDITIONS - self._filled, k - pos)
            self._buf[self._filled : self._filled + take] = block[pos : pos + take]
            pos += take
            self._advance(take)

    def write_tiles(self, start: int, tiles: Tiles) -> None:
        """:meth:`write` with ``encode_shards``, of conditions already laid out by
        :func:`tile_block` (``tile_block(block, writer.chunks[1:3], writer.dtype)``,
        callable in any thread). The tiles are kept, not copied, until their
        shard is written.
        """
        if start != self._written:
            raise StoreError(str(self.path), f"conditions must be written in order (got {start})")
        grid = (self.shards[1] // self.chunks[1], self.shards[2] // self.chunks[2])
        shape = tiles.data.shape
        if not self._encode or shape[:2] != grid or shape[3:] != self.chunks[1:]:
            raise StoreError(
                str(self.path), f"tiles must be (*{grid}, k, *{self.chunks[1:]}) with encode_shards"
            )
        k = tiles.conditions
        pos = 0
        while pos < k:
            take = min(SHARD_CONDITIONS - self._filled, k - pos)
            self._parts.append(tiles.take(pos, pos + take))
            pos += take
            self._advance(take)

    def _advance(self, k: int) -> None:
        """Count k more conditions buffered; flush the shard once it is complete."""
        self._filled += k
        self._written += k
        if self._filled == SHARD_CONDITIONS or self._written == self.n:
            self._flush()

    def _flush(self) -> None:
        s, f = self._buf_start, self._filled
        self._wait()
        if self._encode:
            parts, self._parts = self._parts, []
            self._pending = self._pool.submit(self._write_shard, s, parts)
        else:
            self._buf, self._spare = self._spare, self._buf
            self._pending = self._pool.submit(
                self._tex.__setitem__, slice(s, s + f), self._spare[:f]
            )
        self._buf_start += f
        self._filled = 0

    def _write_shard(self, start: int, parts: list[Tiles]) -> None:
        """Write the shard of conditions ``start ..`` (its parts, in order) as the shard's file."""
        found = shard_pieces(parts, self.chunks)
        if found is None:
            return
        pieces, trailer = found
        crc = 0
        for piece in pieces:
            crc = google_crc32c.extend(crc, piece)
        crc = google_crc32c.extend(crc, trailer)
        rel = Path("texels", "c", str(start // SHARD_CONDITIONS), "0", "0", "0")
        (self.tmp / rel).parent.mkdir(parents=True, exist_ok=True)
        _write_pieces(self.tmp / rel, pieces, trailer, self._staging)
        self._crcs[str(rel)] = f"crc32c:{crc:08x}"

    def commit(self) -> Store:
        """Finish: attributes, checksums, schema check, rename into place."""
        self._wait()
        if self._written != self.n:
            raise StoreError(
                str(self.path), f"only {self._written} of {self.n} conditions were written"
            )
        h, w, c = self.shape
        attrs = {
            "format": FORMAT,
            "version": __version__,
            "image": {"height": h, "width": w, "channels": c, "dtype": self.dtype},
            "chunking": {"chunks": list(self.chunks), "shards": list(self.shards)},
            **self.attrs,
        }
        attrs["checksums"] = _checksums(self.tmp, self._crcs)
        validate(attrs, "store", self.path)
        self._root.attrs.update(attrs)
        atomic.replace(self.tmp, self.path)
        self.tmp = None
        return open_store(self.path)


# --------------------------------------------------------------------------- groups
def _ensure_parent_groups(store_path: Path, name: str) -> None:
    parts = name.split("/")[:-1]
    cur = store_path
    for p in parts:
        cur = cur / p
        meta = cur / "zarr.json"
        if not meta.exists():
            cur.mkdir(parents=True, exist_ok=True)
            atomic.write_bytes(
                meta,
                json.dumps({"zarr_format": 3, "node_type": "group", "attributes": {}}).encode(),
            )


def write_group(
    store_path: str | Path,
    name: str,
    arrays: dict[str, np.ndarray],
    attrs: dict[str, Any],
    chunks: dict[str, tuple[int, ...]] | None = None,
) -> Path:
    """Write (or replace) a group ``name`` (``"analysis"``, ``"synthesis/towel"``) atomically.

    The group is built in a hidden temporary inside the store and renamed into
    place; its attributes gain ``checksums`` of its array files.

    Returns
    -------
    Path of the group directory.
    """
    store_path = Path(store_path)
    if not (store_path / "zarr.json").is_file():
        raise StoreError(str(store_path), "not an hdt store (no zarr.json)")
    _ensure_parent_groups(store_path, name)
    target = store_path / name
    tmp = atomic.temp_sibling(target)
    try:
        g = zarr.open_group(store=str(tmp), mode="w")
        for key, value in arrays.items():
            value = np.ascontiguousarray(value)
            a = g.create_array(
                key,
                shape=value.shape,
                dtype=value.dtype,
                chunks=(chunks or {}).get(key, "auto"),
                compressors=None,
            )
            a[...] = value
        full = dict(attrs)
        full["checksums"] = _checksums(tmp)
        g.attrs.update(json.loads(json.dumps(full)))
        atomic.replace(tmp, target)
    finally:
        atomic.remove(tmp)
    return target


def has_group(store_path: str | Path, name: str) -> bool:
    """True when the store holds a complete group ``name``."""
    return (Path(store_path) / name / "zarr.json").is_file()


def read_group(store_path: str | Path, name: str) -> tuple[dict[str, np.ndarray], dict]:
    """All arrays (read into memory) and attributes of group ``name``.

    Raises
    ------
    StoreError : the group does not exist (names the stage that writes it).
    """
    store_path = Path(store_path)
    if not has_group(store_path, name):
        raise StoreError(str(store_path), f"store has no {name!r} group", field=name)
    g = zarr.open_group(store=str(store_path / name), mode="r")
    with warnings.catch_warnings():
        # a group may hold plain files beside its arrays (analysis/importance.png)
        warnings.filterwarnings("ignore", "Object at .* is not recognized", UserWarning)
        arrays = {k: np.asarray(v[...]) for k, v in g.arrays()}
    return arrays, dict(g.attrs)


def list_groups(store_path: str | Path, parent: str) -> list[str]:
    """Names of the complete child groups of ``parent`` (e.g. the syntheses)."""
    base = Path(store_path) / parent
    if not base.is_dir():
        return []
    return sorted(
        p.name for p in base.iterdir() if not p.name.startswith(".") and (p / "zarr.json").is_file()
    )


# --------------------------------------------------------------------------- checking
@dataclasses.dataclass(frozen=True)
class Finding:
    """One problem :func:`check_store` found: ``level`` is "error" or "warning"."""

    level: str
    where: str
    message: str


def check_store(path: str | Path) -> list[Finding]:
    """Verify a store's structure, schema and every checksum; collect all findings."""
    path = Path(path)
    findings: list[Finding] = []
    if not (path / "zarr.json").is_file():
        stale = atomic.stale_siblings(path)
        msg = "no store here"
        if stale:
            msg += f" ({len(stale)} unfinished temporary write(s) beside it, from a killed run)"
        return [Finding("error", str(path), msg)]
    for stale in atomic.stale_siblings(path):
        findings.append(Finding("warning", str(stale), "unfinished temporary write (ignored)"))
    try:
        root = zarr.open_group(store=str(path), mode="r")
        attrs = dict(root.attrs)
    except (ValueError, OSError) as exc:
        return [Finding("error", str(path), f"unreadable root group: {exc}")]
    for f in schema_findings(attrs, "store"):
        findings.append(Finding("error", str(path / "zarr.json"), f))
    groups = [path] + [
        p.parent for p in sorted(path.rglob("zarr.json")) if p.parent != path and _is_group(p)
    ]
    for gdir in groups:
        if any(part.startswith(".") for part in gdir.relative_to(path).parts):
            continue
        g_attrs = json.loads((gdir / "zarr.json").read_text()).get("attributes", {})
        expected = g_attrs.get("checksums")
        if expected is None:
            if gdir != path and _group_files(gdir):
                findings.append(Finding("error", str(gdir), "group has no checksums"))
            continue
        actual = {str(p.relative_to(gdir)) for p in _group_files(gdir)}
        for rel in sorted(set(expected) - actual):
            findings.append(Finding("error", str(gdir / rel), "file missing"))
        for rel in sorted(actual - set(expected)):
            findings.append(Finding("error", str(gdir / rel), "file not in checksums"))
        for rel in sorted(set(expected) & actual):
            if file_checksum(gdir / rel) != expected[rel]:
                findings.append(Finding("error", str(gdir / rel), "checksum mismatch"))
    return findings


def _is_group(meta: Path) -> bool:
    try:
        return json.loads(meta.read_text()).get("node_type") == "group"
    except (OSError, ValueError):
        return False
