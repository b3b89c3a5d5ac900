"""The .hdt store: lazy reads, atomic writes, schema validation, checksums."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
import zarr

from hdt_pipeline import grids, store
from hdt_pipeline.errors import SchemaError, StoreError
from hdt_pipeline.store import layout, reader

ATTRS = {
    "colorspace": {"config": "ocio://default", "input": ["ACEScg"], "working": "ACEScg"},
    "source": {"kind": "test"},
    "provenance": {"stage": "ingest", "params": {}, "inputs": {}},
    "grid": "coarse",
}


def make_store(path, rng, shape=(24, 20, 3), n=None, dtype="float16"):
    g = grids.grid("coarse")
    n = n or g.n
    data = rng.random((n, *shape), dtype=np.float32)
    with store.StoreWriter(path, g.conditions[:n], shape, ATTRS, dtype=dtype) as w:
        for s in range(0, n, 50):  # deliberately not shard-aligned
            w.write(s, data[s : s + 50])
        st = w.commit()
    return st, data


def test_round_trip_and_lazy_reads(tmp_path, rng):
    st, data = make_store(tmp_path / "s.hdt", rng)
    expect = data.astype(np.float16).astype(np.float32)
    assert st.n == 361 and st.shape == (24, 20, 3) and st.dtype == "float16"
    np.testing.assert_array_equal(store.read_conditions(st, 200), expect[200])
    np.testing.assert_array_equal(store.read_conditions(st, [300, 5, 129]), expect[[300, 5, 129]])
    np.testing.assert_array_equal(
        store.read_block(st, slice(3, 9), slice(0, 4)), expect[:, 3:9, 0:4]
    )
    got = np.concatenate([b for _, b in store.iter_conditions(st)])
    np.testing.assert_array_equal(got, expect)
    assert store.read_conditions(st, 0).dtype == np.float32
    halves = store.read_conditions(st, [300, 5, 129], np.float16)  # as stored, no conversion
    assert halves.dtype == np.float16
    assert halves.tobytes() == data.astype(np.float16)[[300, 5, 129]].tobytes()


def test_float32_store_is_exact(tmp_path, rng):
    st, data = make_store(tmp_path / "s.hdt", rng, n=40, dtype="float32")
    np.testing.assert_array_equal(store.read_conditions(st, list(range(40))), data)


def test_reading_one_condition_touches_only_its_shard(tmp_path, rng, monkeypatch):
    st, _ = make_store(tmp_path / "s.hdt", rng)
    opened = []
    real_open = open

    def spy(file, *a, **k):
        opened.append(str(file))
        return real_open(file, *a, **k)

    monkeypatch.setattr("builtins.open", spy)
    import io

    monkeypatch.setattr(io, "open", spy)
    real_os_open = os.open  # the shard reader's own reads

    def os_spy(file, *a, **k):
        opened.append(str(file))
        return real_os_open(file, *a, **k)

    monkeypatch.setattr(os, "open", os_spy)
    store.read_conditions(st, 300)  # shard 2 of 3 (128 conditions per shard)
    chunk_files = [f for f in opened if os.sep + "texels" + os.sep + "c" in f]
    assert chunk_files, "the read should open chunk files"
    assert all(f.endswith(os.path.join("c", "2", "0", "0", "0")) for f in chunk_files)


def test_chunking_is_recorded_and_sharded(tmp_path, rng):
    st, _ = make_store(tmp_path / "s.hdt", rng)
    assert st.attrs["chunking"]["shards"] == [128, 24, 20, 3]
    assert st.attrs["chunking"]["chunks"] == [16, 24, 20, 3]
    shard_files = list((tmp_path / "s.hdt" / "texels" / "c").rglob("*"))
    assert len([f for f in shard_files if f.is_file()]) == 3


@pytest.mark.parametrize(("side", "tile"), [(72, 36), (127, 64), (130, 44), (64, 64)])
def test_odd_sizes_store_without_padding_waste(tmp_path, rng, side, tile):
    st, data = make_store(tmp_path / "s.hdt", rng, shape=(side, side + 1, 1), n=32)
    assert st.attrs["chunking"]["chunks"][1] == tile
    np.testing.assert_array_equal(
        store.read_conditions(st, 7), data[7].astype(np.float16).astype(np.float32)
    )
    stored = sum(p.stat().st_size for p in (tmp_path / "s.hdt" / "texels").rglob("*"))
    assert stored < 1.1 * data.size * 2 + 4096


def test_failed_write_leaves_previous_store(tmp_path, rng):
    path = tmp_path / "s.hdt"
    st, _ = make_store(path, rng, n=40)
    before = store.read_conditions(st, 3)
    g = grids.grid("coarse")
    with pytest.raises(RuntimeError):
        with store.StoreWriter(path, g.conditions[:40], (24, 20, 3), ATTRS) as w:
            w.write(0, np.zeros((20, 24, 20, 3), np.float32))
            raise RuntimeError("killed")
    np.testing.assert_array_equal(store.read_conditions(store.open_store(path), 3), before)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.hdt"]


def test_commit_requires_every_condition(tmp_path):
    g = grids.grid("coarse")
    with pytest.raises(StoreError, match="only 10 of 20"):
        with store.StoreWriter(tmp_path / "s.hdt", g.conditions[:20], (4, 4, 1), ATTRS) as w:
            w.write(0, np.zeros((10, 4, 4, 1)))
            w.commit()
    assert not any(tmp_path.iterdir())


def test_out_of_order_write_is_refused(tmp_path):
    g = grids.grid("coarse")
    with pytest.raises(StoreError, match="in order"):
        with store.StoreWriter(tmp_path / "s.hdt", g.conditions[:20], (4, 4, 1), ATTRS) as w:
            w.write(5, np.zeros((10, 4, 4, 1)))


def test_schema_rejects_bad_attrs(tmp_path):
    g = grids.grid("coarse")
    bad = dict(ATTRS, colorspace={"config": "x", "input": [], "working": "ACEScg"})
    with pytest.raises(SchemaError, match="colorspace"):
        with store.StoreWriter(tmp_path / "s.hdt", g.conditions[:4], (4, 4, 1), bad) as w:
            w.write(0, np.zeros((4, 4, 4, 1)))
            w.commit()
    assert not any(tmp_path.iterdir())


def test_open_rejects_non_store_and_bad_metadata(tmp_path, rng):
    with pytest.raises(StoreError, match="not an hdt store"):
        store.open_store(tmp_path / "nothing.hdt")
    make_store(tmp_path / "s.hdt", rng, n=8)
    meta = tmp_path / "s.hdt" / "zarr.json"
    doc = json.loads(meta.read_text())
    doc["attributes"]["format"] = "hdt.store/999"
    meta.write_text(json.dumps(doc))
    with pytest.raises(SchemaError, match="schema"):
        store.open_store(tmp_path / "s.hdt")


def test_groups_replace_atomically_and_list(tmp_path, rng):
    make_store(tmp_path / "s.hdt", rng, n=8)
    path = tmp_path / "s.hdt"
    store.write_group(path, "synthesis/a", {"m": np.zeros((3, 3), np.int32)}, {"v": 1})
    store.write_group(path, "synthesis/a", {"m": np.ones((3, 3), np.int32)}, {"v": 2})
    store.write_group(path, "synthesis/b", {"m": np.ones((2, 2), np.int32)}, {})
    arrays, attrs = store.read_group(path, "synthesis/a")
    assert attrs["v"] == 2 and arrays["m"].sum() == 9
    assert store.list_groups(tmp_path / "s.hdt", "synthesis") == ["a", "b"]
    assert not [p for p in (tmp_path / "s.hdt" / "synthesis").iterdir() if p.name.startswith(".")]
    with pytest.raises(StoreError, match="no 'analysis' group"):
        store.read_group(tmp_path / "s.hdt", "analysis")


def test_group_write_failure_keeps_old_group(tmp_path, rng):
    make_store(tmp_path / "s.hdt", rng, n=8)
    store.write_group(tmp_path / "s.hdt", "analysis", {"e": np.arange(3.0)}, {"v": 1})
    with pytest.raises(TypeError):
        store.write_group(tmp_path / "s.hdt", "analysis", {"e": np.arange(3.0)}, {"v": object()})
    assert store.read_group(tmp_path / "s.hdt", "analysis")[1]["v"] == 1


def test_check_store_finds_corruption_and_leftovers(tmp_path, rng):
    path = tmp_path / "s.hdt"
    make_store(path, rng, n=8)
    store.write_group(path, "analysis", {"e": np.arange(5.0)}, {})
    assert store.check_store(path) == []
    chunk = next(p for p in (path / "texels" / "c").rglob("*") if p.is_file())
    raw = bytearray(chunk.read_bytes())
    raw[10] ^= 0xFF
    chunk.write_bytes(bytes(raw))
    (path / "analysis" / "e" / "c" / "0").unlink()
    found = store.check_store(path)
    msgs = sorted(f.message for f in found if f.level == "error")
    assert msgs == ["checksum mismatch", "file missing"]
    (tmp_path / ".s.hdt.tmp-1-abc").mkdir()
    assert any(f.level == "warning" for f in store.check_store(path))


def test_check_store_on_missing_store_mentions_killed_run(tmp_path):
    (tmp_path / ".s.hdt.tmp-1-abc").mkdir()
    (f,) = store.check_store(tmp_path / "s.hdt")
    assert f.level == "error" and "unfinished temporary" in f.message


def test_texels_array_is_zarr_v3(tmp_path, rng):
    st, _ = make_store(tmp_path / "s.hdt", rng, n=8)
    arr = st.texels()
    assert isinstance(arr, zarr.Array) and arr.metadata.zarr_format == 3


@pytest.mark.parametrize(
    ("shape", "n", "dtype"),
    [((24, 20, 3), 361, "float16"), ((72, 73, 1), 140, "float16"), ((130, 131, 2), 20, "float32")],
)
def test_conditions_read_through_the_shard_index_are_zarrs(tmp_path, rng, shape, n, dtype):
    """The direct shard reader gives zarr's values: odd sizes (edge tiles), a partial last
    shard, float32, repeats and any order; so does the zarr path it falls back to."""
    st, _ = make_store(tmp_path / "s.hdt", rng, shape=shape, n=n, dtype=dtype)
    assert reader.direct_chunks(st.texels()) == tuple(st.attrs["chunking"]["chunks"])
    idx = np.concatenate([rng.integers(0, n, 40), [n - 1, 0, n - 1]])
    want = np.asarray(st.texels()[:], dtype=np.float32)[idx]
    np.testing.assert_array_equal(store.read_conditions(st, idx), want)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reader, "direct_chunks", lambda arr: None)
        np.testing.assert_array_equal(store.read_conditions(st, idx), want)


def test_empty_chunks_and_an_empty_shard_read_as_zeros(tmp_path, rng):
    """zarr writes no chunk that is all +0, and no file for a shard with none: both read +0."""
    g = grids.grid("coarse")
    data = rng.random((300, 8, 8, 3), dtype=np.float32)
    data[16:32] = 0.0  # one inner chunk of shard 0
    data[128:256] = 0.0  # all of shard 1
    with store.StoreWriter(tmp_path / "s.hdt", g.conditions[:300], (8, 8, 3), ATTRS) as w:
        w.write(0, data)
        st = w.commit()
    assert not (tmp_path / "s.hdt" / layout.shard_key(1)).exists()
    idx = np.array([20, 3, 130, 255, 299, 31])
    want = data[idx].astype(np.float16).astype(np.float32)
    np.testing.assert_array_equal(store.read_conditions(st, idx), want)
    np.testing.assert_array_equal(np.asarray(st.texels()[idx.tolist()], np.float32), want)


@pytest.mark.parametrize(
    ("shards", "chunks", "compressed", "found"),
    [
        (None, (128, 64, 64, 3), False, None),  # not sharded
        ((128, 64, 64, 3), (16, 64, 64, 3), True, None),  # zarr's default compressor
        ((128, 128, 128, 3), (16, 64, 64, 3), False, None),  # shards wider than the tiles
        ((128, 64, 64, 3), (16, 64, 64, 1), False, None),  # chunks that split the channels
        ((128, 64, 64, 3), (16, 64, 64, 3), False, (16, 64, 64, 3)),  # ours
    ],
)
def test_a_layout_the_shard_reader_does_not_know_goes_through_zarr(
    tmp_path, shards, chunks, compressed, found
):
    arr = zarr.create_array(
        tmp_path / "a.zarr",
        shape=(256, 64, 64, 3),
        shards=shards,
        chunks=chunks,
        dtype="float16",
        **({} if compressed else {"compressors": None}),
    )
    assert reader.direct_chunks(arr) == found
