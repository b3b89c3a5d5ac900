"""Reading a store: open it, then read conditions, blocks of texels or everything in order.

Every read goes through the store's :class:`~._integrity.VerifyingStore`: a
texel shard or the ``conditions`` array is checked against its recorded
CRC-32C the first time the :class:`Store` object touches it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import zarr
from zarr.codecs import BytesCodec, Crc32cCodec, ShardingCodec, ShardingCodecIndexLocation

from ..errors import StoreError
from ..grids import Grid, grid_from_conditions
from ..schemas import validate
from ._integrity import VerifyingStore
from ._shards import read_shard_rows
from .layout import CONDITIONS, SHARD_CONDITIONS, TEXELS, shard_key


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
    #: the store's files, each verified on its first read through this object
    _files: VerifyingStore = dataclasses.field(repr=False, compare=False)

    @property
    def n(self) -> int:
        return int(self.conditions.shape[0])

    @property
    def grid(self) -> Grid:
        return grid_from_conditions(self.conditions, name=self.attrs.get("grid", "store"))

    def texels(self) -> zarr.Array:
        """The lazy on-disk ``texels`` array (for callers that slice it themselves);
        each shard file is verified the first time a slice touches it."""
        return zarr.open_array(store=self._files, path=TEXELS, mode="r")


def open_store(path: str | Path) -> Store:
    """Open a store read-only, validating its root attributes and its conditions' checksum.

    Raises
    ------
    StoreError : missing, not a store, metadata that fails ``schemas/store.schema.json``,
        or a damaged ``conditions`` file.
    """
    path = Path(path)
    if not (path / "zarr.json").is_file():
        raise StoreError(str(path), "not an hdt store (no zarr.json); run `hdt ingest` first")
    try:
        files = VerifyingStore.of_group(path)
        root = zarr.open_group(store=files, mode="r")
        attrs = dict(root.attrs)
        validate(attrs, "store", path)
        conditions = np.asarray(root[CONDITIONS][:], dtype=np.float64)
        tex = root[TEXELS]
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
        _files=files,
    )


def read_conditions(
    store: Store, index: np.ndarray | list[int] | int, dtype: np.dtype | type = np.float32
) -> np.ndarray:
    """Texels of some conditions (any order, repeats allowed).

    ``store`` may also be any :class:`~.source.TexelSource` (a ``.btf``): its own
    ``read_conditions`` then decodes them (float32 whatever ``dtype``).

    The store's shard files (each verified on its first read) are read through
    their index, inner chunk by inner chunk (:func:`._shards.read_shard_rows`);
    a layout that reader does not know goes through zarr, per inner chunk of
    ``INNER_CONDITIONS`` (one contiguous slice from the first to the last wanted
    condition of each chunk touched; an orthogonal selection is 4-40x slower).

    Returns
    -------
    (k, H, W, C) ``dtype`` (float32, or the stored float16 as it is: no conversion),
    or (H, W, C) for a scalar index.
    """
    if not isinstance(store, Store):
        return store.read_conditions(index)
    if np.isscalar(index):
        return read_conditions(store, [int(index)], dtype)[0]
    idx = np.asarray(index, dtype=np.int64).reshape(-1)
    out = np.empty((idx.size, *store.shape), dtype)
    if idx.size == 0:
        return out
    if idx.min() < 0 or idx.max() >= store.n:
        raise StoreError(str(store.path), f"condition index out of range [0, {store.n})")
    arr = store.texels()
    chunks = direct_chunks(arr)
    if chunks is not None:
        read_direct(store, idx, chunks, out)
    else:
        read_through_zarr(arr, idx, int(store.attrs["chunking"]["chunks"][0]), out)
    return out


def read_direct(store: Store, idx: np.ndarray, chunks: tuple[int, ...], out: np.ndarray) -> None:
    """Conditions ``idx`` ((k,) int64, in range) into ``out`` ((k, H, W, C) float) through
    the shard files' index (:func:`._shards.read_shard_rows`; layout: :func:`direct_chunks`)."""
    shard_of = idx // SHARD_CONDITIONS
    for s in np.unique(shard_of):
        rows = np.flatnonzero(shard_of == s)
        key = shard_key(int(s))
        if store._files.verify(key):
            local = idx[rows] - int(s) * SHARD_CONDITIONS
            read_shard_rows(store._files.path(key), local, chunks, store.dtype, out, rows)
        else:  # no file: every chunk of the shard empty
            out[rows] = 0.0


def read_through_zarr(arr: zarr.Array, idx: np.ndarray, per_chunk: int, out: np.ndarray) -> None:
    """:func:`read_direct`'s result by zarr: one slice per inner chunk of ``per_chunk``
    conditions touched, from its first to its last wanted condition."""
    chunk_of = idx // per_chunk
    for c in np.unique(chunk_of):
        rows = np.flatnonzero(chunk_of == c)
        lo, hi = int(idx[rows].min()), int(idx[rows].max())
        block = np.asarray(arr[lo : hi + 1])
        out[rows] = block[idx[rows] - lo]


def direct_chunks(arr: zarr.Array) -> tuple[int, ...] | None:
    """The inner chunk of ``texels`` when :func:`._shards.read_shard_rows` reads its
    shards: one shard per ``SHARD_CONDITIONS`` conditions holding whole images padded
    to whole inner tiles (the tile grid the reader derives from the image size) and
    every channel, uncompressed little-endian inner chunks, the index at the end; else
    None."""
    meta = arr.metadata
    codecs = getattr(meta, "codecs", ())
    if len(codecs) != 1 or not isinstance(codecs[0], ShardingCodec):
        return None
    shard, shape = tuple(meta.chunk_grid.chunk_shape), tuple(arr.shape)
    sharding = codecs[0]
    chunks = tuple(int(c) for c in sharding.chunk_shape)
    padded = tuple(-(-n // c) * c for n, c in zip(shape[1:3], chunks[1:3], strict=True))
    if (
        shard[0] != SHARD_CONDITIONS
        or SHARD_CONDITIONS % chunks[0]
        or shard[1:3] != padded
        or shard[3] != shape[3]
        or chunks[3] != shape[3]
        or sharding.codecs != (BytesCodec(endian="little"),)
        or sharding.index_codecs != (BytesCodec(endian="little"), Crc32cCodec())
        or sharding.index_location != ShardingCodecIndexLocation.end
    ):
        return None
    return chunks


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
