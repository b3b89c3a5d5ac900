"""Ingest writes its store's shards itself (``StoreWriter(encode_shards=True)``):
the files must be zarr's, byte for byte, and the recorded checksums theirs."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np
import pytest

from hdt_pipeline import store
from hdt_pipeline.errors import StoreError
from hdt_pipeline.hashing import file_checksum
from hdt_pipeline.store import _shards

ATTRS = {
    "colorspace": {"config": "ocio://default", "input": ["ACEScg"], "working": "ACEScg"},
    "source": {"kind": "test"},
    "provenance": {"stage": "ingest", "params": {}, "inputs": {}},
    "grid": "manifest",
}


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name != "zarr.json"
    }


def _write(path: Path, data: np.ndarray, encode: bool) -> store.Store:
    n = data.shape[0]
    cond = np.stack([np.linspace(0, 1.5, n), np.linspace(0, 6, n), np.zeros(n), np.zeros(n)], 1)
    with store.StoreWriter(path, cond, data.shape[1:], ATTRS, str(data.dtype), encode) as w:
        for s in range(0, n, 37):  # not shard-aligned
            w.write(s, data[s : s + 37])
        return w.commit()


@pytest.mark.parametrize(
    ("shape", "dtype"),
    [((300, 127, 72, 3), "float16"), ((129, 20, 30, 1), "float32"), ((256, 64, 64, 4), "float16")],
)
def test_encoded_shards_are_zarrs_bytes(tmp_path, rng, shape, dtype):
    data = rng.standard_normal(shape).astype(dtype)
    data[5:40] = 0.0  # whole empty inner chunks: zarr leaves them out
    data[50, :10] = -0.0  # a negative zero is not empty
    data[60:77] = -0.0
    ours = _write(tmp_path / "ours.hdt", data, True)
    theirs = _write(tmp_path / "zarr.hdt", data, False)
    assert _files(ours.path) == _files(theirs.path)
    assert ours.attrs["checksums"] == theirs.attrs["checksums"]
    assert store.check_store(ours.path) == []
    got = store.read_conditions(ours, range(shape[0]))
    np.testing.assert_array_equal(got.view(np.uint32), data.astype(np.float32).view(np.uint32))


def _file_bytes(parts: list[store.Tiles], chunks: tuple[int, ...]) -> bytes | None:
    found = _shards.shard_pieces(parts, chunks)
    if found is None:
        return None
    pieces, trailer = found
    return b"".join(p.tobytes() for p in pieces) + trailer


def test_shard_layout_by_hand():
    block = np.zeros((2, 2, 2, 1), np.float16)
    block[1, 1, 1, 0] = 1.0  # only inner chunk (1, 1, 1, 0) of (1, 1, 1, 1) holds data
    tiles = store.tile_block(block, (1, 1), "float16")
    assert tiles.data.shape == (2, 2, 2, 1, 1, 1)
    assert tiles.nonzero.tolist() == [
        [[False, False], [False, False]],
        [[False, False], [False, True]],
    ]
    data = _file_bytes([tiles], (1, 1, 1, 1))
    index = np.frombuffer(data[2:-4], "<u8").reshape(store.SHARD_CONDITIONS, 2, 2, 1, 2)
    assert data[:2] == np.float16(1.0).tobytes()
    assert index[1, 1, 1, 0].tolist() == [0, 2]
    assert (np.delete(index.reshape(-1, 2), 1 * 4 + 1 * 2 + 1, axis=0) == 2**64 - 1).all()
    empty = store.tile_block(np.zeros_like(block), (1, 1), "float16")
    assert _file_bytes([empty], (1, 1, 1, 1)) is None


def test_tile_block_pads_with_positive_zeros_and_aligns():
    block = np.full((3, 5, 7, 2), -1.0, np.float32)
    block[1] = -0.0  # a negative zero is not empty
    tiles = store.tile_block(block, (3, 4), "float16")
    assert tiles.data.shape == (2, 2, 3, 3, 4, 2) and tiles.data.dtype == np.float16
    assert tiles.data.ctypes.data % 4096 == 0 and tiles.nonzero.all()
    whole = tiles.data.transpose(2, 0, 3, 1, 4, 5).reshape(3, 6, 8, 2)
    assert (whole[[0, 2], :5, :7] == -1).all()
    assert (whole[:, 5:].view(np.uint16) == 0).all() and (
        whole[:, :, 7:].view(np.uint16) == 0
    ).all()


def test_aligned_shards_are_written_from_the_tiles_themselves(tmp_path, rng, monkeypatch):
    data = rng.standard_normal((150, 64, 64, 3)).astype(np.float16)  # 24,576 B per tile
    written = []
    real = _shards._write_pieces

    def spy(path, pieces, trailer, staging):
        written.append((len(pieces), staging))
        real(path, pieces, trailer, staging)

    monkeypatch.setattr(_shards, "_write_pieces", spy)
    ours = _write(tmp_path / "ours.hdt", data, True)
    # no staging copy: each inner chunk is its runs in the blocks of 37 written
    # (8 chunks, 3 of them split) and, past the array's end, zeros
    assert written == [(11, None), (4, None)]
    assert _files(ours.path) == _files(_write(tmp_path / "zarr.hdt", data, False).path)


def test_checksum_of_an_encoded_shard_is_the_files(tmp_path, rng):
    data = rng.random((130, 8, 8, 3)).astype(np.float16)
    st = _write(tmp_path / "s.hdt", data, True)
    for rel, crc in st.attrs["checksums"].items():
        assert file_checksum(st.path / rel) == crc


@pytest.mark.parametrize("refuse", ["no O_DIRECT", "EINVAL"])
def test_shards_written_through_the_page_cache_where_o_direct_fails(
    tmp_path, rng, monkeypatch, refuse
):
    data = rng.random((140, 9, 7, 3)).astype(np.float16)
    want = _files(_write(tmp_path / "zarr.hdt", data, False).path)
    if refuse == "no O_DIRECT":
        monkeypatch.delattr(os, "O_DIRECT", raising=False)
    else:
        real_open = os.open

        def fake_open(path, flags, *args, **kw):
            if flags & os.O_DIRECT:
                raise OSError(errno.EINVAL, "Invalid argument")
            return real_open(path, flags, *args, **kw)

        monkeypatch.setattr(os, "open", fake_open)
    assert _files(_write(tmp_path / "ours.hdt", data, True).path) == want


def test_write_tiles_checks_the_layout(tmp_path, rng):
    data = rng.random((20, 9, 7, 3)).astype(np.float16)
    cond = np.zeros((20, 4))
    with store.StoreWriter(tmp_path / "a.hdt", cond, (9, 7, 3), ATTRS, "float16", True) as w:
        with pytest.raises(StoreError, match="tiles must be"):
            w.write_tiles(0, store.tile_block(data, (3, 7), "float16"))  # not its inner tile
        with pytest.raises(StoreError, match="blocks must be"):
            w.write(0, data[:, :8])
        w.write_tiles(0, store.tile_block(data[:12], w.chunks[1:3], w.dtype))
        w.write(12, data[12:])  # both entry points feed the same shard
        got = store.read_conditions(w.commit(), range(20))
    np.testing.assert_array_equal(got, data.astype(np.float32))
    with store.StoreWriter(tmp_path / "b.hdt", cond, (9, 7, 3), ATTRS) as w:
        with pytest.raises(StoreError, match="encode_shards"):
            w.write_tiles(0, store.tile_block(data, w.chunks[1:3], w.dtype))
