"""Creating a store: :class:`StoreWriter`, conditions in order, a shard at a time.

The writer buffers conditions until a shard (``SHARD_CONDITIONS``) is complete
and has it written by a background thread while the caller decodes the next
ones (double buffering). How a shard's conditions are received and written is
one of two strategies: :class:`_ZarrShards` copies blocks into a shard buffer
that zarr's codec pipeline encodes; :class:`_EncodedShards` keeps conditions
laid out tile by tile (:func:`tile_block`), uncopied, and writes the shard's
file itself (:mod:`._shards`: the same bytes, a fraction of the CPU, past the
page cache).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import zarr

from .. import __version__, atomic
from ..errors import StoreError
from ..schemas import validate
from . import _shards
from ._integrity import checksums
from ._shards import Tiles, tile_block
from .layout import (
    CONDITIONS,
    DTYPES,
    FORMAT,
    INNER_CONDITIONS,
    SHARD_CONDITIONS,
    TEXELS,
    inner_tile,
    shard_key,
)
from .reader import Store, open_store


class _ShardStrategy(Protocol):
    """How a :class:`StoreWriter` receives the conditions of the shard being filled and
    writes it. One that ``takes_tiles`` also has ``add_tiles(at, tiles)``;
    ``checksums`` holds those of the files it wrote, where it knows them."""

    takes_tiles: bool
    checksums: dict[str, str]

    def add_block(self, at: int, block: np.ndarray) -> None: ...

    def shard_job(self, start: int, count: int) -> Callable[[], None]: ...


class _ZarrShards:
    """Blocks copied into a shard buffer; zarr encodes and writes each full shard.

    Takes blocks only (:meth:`StoreWriter.write`); the files' checksums are
    computed by reading them back at commit.
    """

    takes_tiles = False

    def __init__(self, tex: zarr.Array) -> None:
        self._tex = tex
        self._buf = np.zeros((SHARD_CONDITIONS, *tex.shape[1:]), dtype=tex.dtype)
        self._spare = np.zeros_like(self._buf)
        self.checksums: dict[str, str] = {}

    def add_block(self, at: int, block: np.ndarray) -> None:
        """Conditions ``at .. at+k`` of the shard being filled: block (k, H, W, C)."""
        self._buf[at : at + block.shape[0]] = block

    def shard_job(self, start: int, count: int) -> Callable[[], None]:
        """The write of the filled shard (conditions ``start .. start+count``), to run
        in the background while the other buffer fills."""
        self._buf, self._spare = self._spare, self._buf
        part = self._spare[:count]
        return lambda: self._tex.__setitem__(slice(start, start + count), part)


class _EncodedShards:
    """Conditions kept as their tiles, uncopied; each shard's file written by :mod:`._shards`.

    Takes blocks (laid out on arrival) and tiles; records each file's checksum
    from the bytes it wrote.
    """

    takes_tiles = True

    def __init__(self, folder: Path, chunks: tuple[int, ...], shards: tuple[int, ...], dtype: str):
        self._folder = folder
        self._chunks = chunks
        self._dtype = dtype
        self._parts: list[Tiles] = []  # the conditions of the shard being filled
        self._staging = _shards.staging_buffer(shards, chunks, np.dtype(dtype).itemsize)
        self.checksums: dict[str, str] = {}

    def add_block(self, at: int, block: np.ndarray) -> None:
        """Conditions ``at ..`` of the shard being filled: block (k, H, W, C), laid out here."""
        self.add_tiles(at, tile_block(block, self._chunks[1:3], self._dtype))

    def add_tiles(self, at: int, tiles: Tiles) -> None:
        """Conditions ``at ..`` of the shard being filled, kept as they are."""
        self._parts.append(tiles)

    def shard_job(self, start: int, count: int) -> Callable[[], None]:
        """The write of the filled shard's file (conditions ``start .. start+count``)."""
        parts, self._parts = self._parts, []
        return lambda: self._write(start // SHARD_CONDITIONS, parts)

    def _write(self, shard: int, parts: list[Tiles]) -> None:
        key = shard_key(shard)
        crc = _shards.write_shard(self._folder / key, parts, self._chunks, self._staging)
        if crc is not None:
            self.checksums[str(Path(key))] = crc


@dataclasses.dataclass(frozen=True)
class ShardFiles:
    """Where tasks in other processes write the shards of a store being created (picklable).

    From :meth:`StoreWriter.shard_files`; each task writes whole shards
    (:meth:`write`) and hands the checksum back to the writer's process
    (:meth:`StoreWriter.shard_written`), which records them at commit.

    Attributes
    ----------
    folder : the store's temporary folder (on a file system every worker mounts)
    chunks : the inner chunk (conditions, th, tw, C)
    """

    folder: Path
    chunks: tuple[int, ...]

    def write(self, shard: int, parts: list[Tiles]) -> str | None:
        """Write shard ``shard`` from its conditions' tiles, in order from its first
        (:func:`tile_block`); its checksum, None when all its texels are +0 (no file).

        Raises
        ------
        FileNotFoundError : the temporary store is gone (its writer stopped); nothing written.
        """
        return _shards.write_shard(self.folder / shard_key(shard), parts, self.chunks, None, False)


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
    encode_shards : write each shard's file with :mod:`._shards` (the same
        bytes, a fraction of the CPU) instead of through zarr's codec pipeline;
        its CRC-32C is then computed from those bytes, not by re-reading the
        file. Callers may then hand over conditions already laid out by
        :func:`tile_block` with :meth:`write_tiles`, kept uncopied until their
        shard is written (a caller must not modify them after). Or tasks
        elsewhere write whole shards through :meth:`shard_files`, reported in
        order with :meth:`shard_written`.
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
        th, tw = inner_tile(h), inner_tile(w)
        self.chunks = (INNER_CONDITIONS, th, tw, c)
        self.shards = (SHARD_CONDITIONS, th * -(-h // th), tw * -(-w // tw), c)
        self.tmp: Path | None = None
        self._encode = encode_shards
        self._shards: _ShardStrategy | None = None
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="hdt-store")
        self._pending: Future | None = None
        self._buf_start = 0
        self._filled = 0
        self._written = 0

    def __enter__(self) -> StoreWriter:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = atomic.temp_sibling(self.path)
        root = zarr.open_group(store=str(self.tmp), mode="w")
        tex = root.create_array(
            TEXELS,
            shape=(self.n, *self.shape),
            dtype=self.dtype,
            chunks=self.chunks,
            shards=self.shards,
            compressors=None,
            fill_value=0.0,
            dimension_names=("condition", "y", "x", "channel"),
        )
        cond = root.create_array(
            CONDITIONS, shape=self.conditions.shape, dtype="float64", compressors=None
        )
        cond[:] = self.conditions
        self._root = root
        if self._encode:
            self._shards = _EncodedShards(self.tmp, self.chunks, self.shards, self.dtype)
        else:
            self._shards = _ZarrShards(tex)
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

    def _check_start(self, start: int) -> None:
        if start != self._written:
            raise StoreError(str(self.path), f"conditions must be written in order (got {start})")

    def write(self, start: int, block: np.ndarray) -> None:
        """Write conditions ``start .. start+k`` in order: block (k, H, W, C) float.

        Conditions must arrive in increasing order without gaps; they are
        buffered and flushed a whole shard at a time.
        """
        self._check_start(start)
        if np.shape(block)[1:] != self.shape:
            raise StoreError(
                str(self.path), f"blocks must be (k, *{self.shape}), got {np.shape(block)}"
            )
        block = np.asarray(block)
        add = self._shards.add_block
        self._receive(block.shape[0], lambda at, a, b: add(at, block[a:b]))

    def write_tiles(self, start: int, tiles: Tiles) -> None:
        """:meth:`write` with ``encode_shards``, of conditions already laid out by
        :func:`tile_block` (``tile_block(block, writer.chunks[1:3], writer.dtype)``,
        callable in any thread). The tiles are kept, not copied, until their
        shard is written.
        """
        self._check_start(start)
        grid = (self.shards[1] // self.chunks[1], self.shards[2] // self.chunks[2])
        shape = tiles.data.shape
        if not self._shards.takes_tiles or shape[:2] != grid or shape[3:] != self.chunks[1:]:
            raise StoreError(
                str(self.path), f"tiles must be (*{grid}, k, *{self.chunks[1:]}) with encode_shards"
            )
        add = self._shards.add_tiles
        self._receive(tiles.conditions, lambda at, a, b: add(at, tiles.take(a, b)))

    def shard_files(self) -> ShardFiles:
        """The target tasks of other processes write whole shards to (``encode_shards``);
        every shard's folder is created here, the files by the tasks."""
        if not self._shards.takes_tiles:
            raise StoreError(str(self.path), "shard_files needs encode_shards")
        for shard in range(-(-self.n // SHARD_CONDITIONS)):
            (self.tmp / shard_key(shard)).parent.mkdir(parents=True, exist_ok=True)
        return ShardFiles(self.tmp, self.chunks)

    def shard_written(self, shard: int, checksum: str | None) -> None:
        """Shard ``shard`` was written through :meth:`shard_files` (shards in order, none
        mixed with :meth:`write`); ``checksum`` is what :meth:`ShardFiles.write` returned."""
        self._check_start(shard * SHARD_CONDITIONS)
        if self._filled:
            raise StoreError(str(self.path), "a shard is half filled by write()")
        if checksum is not None:
            self._shards.checksums[str(Path(shard_key(shard)))] = checksum
        self._written = min(self.n, self._written + SHARD_CONDITIONS)
        self._buf_start = self._written

    def _receive(self, k: int, add: Callable[[int, int, int], None]) -> None:
        """Hand ``k`` conditions to the strategy a shard at a time: ``add(at, a, b)`` gives
        it the block's conditions ``a .. b`` as conditions ``at ..`` of the shard being filled."""
        pos = 0
        while pos < k:
            take = min(SHARD_CONDITIONS - self._filled, k - pos)
            add(self._filled, pos, pos + take)
            pos += take
            self._filled += take
            self._written += take
            if self._filled == SHARD_CONDITIONS or self._written == self.n:
                self._flush()

    def _flush(self) -> None:
        """Have the complete shard written in the background (after the previous one)."""
        self._wait()
        self._pending = self._pool.submit(self._shards.shard_job(self._buf_start, self._filled))
        self._buf_start += self._filled
        self._filled = 0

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
        attrs["checksums"] = checksums(self.tmp, self._shards.checksums)
        validate(attrs, "store", self.path)
        self._root.attrs.update(attrs)
        atomic.replace(self.tmp, self.path)
        self.tmp = None
        return open_store(self.path)
