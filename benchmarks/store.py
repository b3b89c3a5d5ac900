"""Store access patterns: our chunking against two alternatives, in the same run.

Three reads matter to the stages: one condition (rendering, export), a block
of texels under every condition (analysis), and one streaming pass over
everything (ingest checks, features). Each layout is written with the same
random half floats and timed on all three; the best of three repeats counts.

A second table prices integrity on read: the store's readers, which check
every file against its CRC-32C before handing out its texels, against the
same readers over the same files without that layer, a fresh ``Store`` each
repeat so that every shard is checked again. A third compares the two ways
``read_conditions`` can read scattered conditions of our layout: through the
shard files' index (the default) and through zarr's partial shard reads.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import zarr
from zarr.storage import LocalStore

from hdt_pipeline.progress import ProgressFn, report
from hdt_pipeline.store import Store, StoreWriter, iter_conditions, open_store, read_conditions
from hdt_pipeline.store._integrity import VerifyingStore, recorded_checksums
from hdt_pipeline.store.reader import direct_chunks, read_direct, read_through_zarr

from . import BenchResult, Table, best_time

#: integrity on read may cost at most this much of a plain streaming pass (issue 15)
INTEGRITY_BUDGET = 1.10

#: name -> (inner chunks, shards) as functions of (n, H, W, C); ours is first.
LAYOUTS = {
    "ours: shards of 128 conditions, chunks 16x64x64": lambda n, h, w, c: (
        (16, min(h, 64), min(w, 64), c),
        (128, h, w, c),
    ),
    "one chunk per condition": lambda n, h, w, c: ((1, h, w, c), None),
    "shards of 128 conditions, chunks 4x64x64": lambda n, h, w, c: (
        (4, min(h, 64), min(w, 64), c),
        (128, h, w, c),
    ),
    "chunks 16x32x32, no shards": lambda n, h, w, c: ((16, min(h, 32), min(w, 32), c), None),
}


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    n, h, w, c = (512, 64, 64, 3) if quick else (4096, 128, 128, 3)
    rng = np.random.default_rng(0)
    data = rng.random((128, h, w, c), dtype=np.float32).astype(np.float16)
    rows = []
    for i, (name, layout) in enumerate(LAYOUTS.items()):
        report(progress, i, len(LAYOUTS), name)
        chunks, shards = layout(n, h, w, c)
        arr = zarr.open_group(store=str(workdir / f"layout{i}.zarr"), mode="w").create_array(
            "texels",
            shape=(n, h, w, c),
            dtype="float16",
            chunks=chunks,
            shards=shards,
            compressors=None,
            fill_value=0.0,
        )
        t0 = time.perf_counter()
        for s in range(0, n, 128):
            arr[s : s + 128] = data
        t_write = time.perf_counter() - t0
        idx = rng.integers(0, n, 16)
        t_one = best_time(lambda arr=arr, idx=idx: [arr[int(k)] for k in idx]) / len(idx)
        t_block = best_time(lambda arr=arr: arr[:, 0:32, 0:32, :])
        t_all = best_time(lambda arr=arr: arr[:])
        files = sum(1 for p in (workdir / f"layout{i}.zarr" / "texels").rglob("*") if p.is_file())
        rows.append(
            [name, files, t_write, t_one * 1e3, t_block, t_all, n * h * w * c * 2 / t_all / 1e6]
        )
    integrity, ratio = _integrity_table(workdir, data, n, rng)
    scattered, direct_ratio = _scattered_table(workdir / "integrity.hdt", n, rng)
    ours = rows[0]
    checks = {
        "scattered conditions (a tenth of the store) read through the shard index at least "
        "2x faster than through zarr": direct_ratio <= 0.5,
        f"integrity on read: full pass within {INTEGRITY_BUDGET:.2f}x a plain read": ratio
        <= INTEGRITY_BUDGET,
        # the trade-off of 16-condition inner chunks: a single condition reads the tiles
        # of 16, in exchange for block reads across all conditions 16x fewer chunks
        "one-condition read within 5x of one chunk per condition": ours[3] <= 5 * rows[1][3],
        "32x32 block read at least 2x faster than one chunk per condition": ours[4] * 2
        <= rows[1][4],
    }
    table = Table(
        title=f"Store layouts: {n} conditions x {h}x{w}x{c} float16",
        columns=[
            "layout",
            "files",
            "write s",
            "one condition ms",
            "32x32 block, all conditions s",
            "full read s",
            "full read MB/s",
        ],
        rows=rows,
        note="best of 3; the same machine and data in one run",
    )
    return BenchResult(stage="store", tables=[table, integrity, scattered], checks=checks)


def _integrity_table(
    workdir: Path, data: np.ndarray, n: int, rng: np.random.Generator
) -> tuple[Table, float]:
    """The store's readers with and without checking every file they read, best of 3."""
    from hdt_pipeline import grids

    g = grids.grid("paper127")
    path = workdir / "integrity.hdt"
    attrs = {
        "colorspace": {"config": "bench", "input": ["bench"], "working": "bench"},
        "source": {"kind": "bench"},
        "provenance": {"stage": "bench", "params": {}, "inputs": {}},
    }
    with StoreWriter(path, g.conditions[:n], data.shape[1:], attrs, "float16", True) as w:
        for s in range(0, n, 128):
            w.write(s, data[: min(128, n - s)].astype(np.float32))
        w.commit()

    def unchecked() -> Store:
        """The same reader over the same files, every file taken as verified (the baseline)."""
        st = open_store(path)
        listed = recorded_checksums(path) or {}
        trusted = VerifyingStore(LocalStore(path, read_only=True), listed, set(listed))
        return dataclasses.replace(st, _files=trusted)

    def full(opened) -> None:
        for _ in iter_conditions(opened()):
            pass

    rows = [["full pass (all conditions, shard by shard)", full]]
    for k in (16, 256):
        idx = np.sort(rng.choice(n, k, replace=False))
        rows.append([f"{k} scattered conditions", lambda o, idx=idx: read_conditions(o(), idx)])
    out = []
    for name, fn in rows:
        t_checked = best_time(lambda fn=fn: fn(lambda: open_store(path)))
        t_plain = best_time(lambda fn=fn: fn(unchecked))
        out.append([name, t_plain, t_checked, t_checked / t_plain])
    table = Table(
        title=f"Integrity on read: {n} conditions x {'x'.join(map(str, data.shape[1:]))} float16",
        columns=["read", "unchecked s", "checked s", "ratio"],
        rows=out,
        note="the store's readers with and without the checking layer; best of 3, a fresh "
        "Store each time (every shard it touches is checked again); a sparse read checks "
        "whole shard files, so it pays for every shard it touches",
    )
    return table, out[0][3]


def _scattered_table(path: Path, n: int, rng: np.random.Generator) -> tuple[Table, float]:
    """``read_conditions``' two readers on the same scattered conditions, every shard
    verified before timing, best of 3; returns the table and direct / zarr at n / 10."""
    store = open_store(path)
    read_conditions(store, np.arange(n))  # every shard verified once, outside the timing
    arr = store.texels()
    chunks, per_chunk = direct_chunks(arr), int(store.attrs["chunking"]["chunks"][0])
    out, ratio = [], 0.0
    for k in (16, n // 10, n // 2):
        idx = np.sort(rng.choice(n, k, replace=False))
        dst = np.empty((k, *store.shape), np.float32)
        t_zarr = best_time(lambda idx=idx, dst=dst: read_through_zarr(arr, idx, per_chunk, dst))
        t_direct = best_time(lambda idx=idx, dst=dst: read_direct(store, idx, chunks, dst))
        ratio = t_direct / t_zarr if k == n // 10 else ratio
        out.append([k, t_zarr, t_direct, t_direct / t_zarr])
    title = f"Scattered conditions of {n}: through the shard index against zarr"
    note = (
        "store.read_conditions' readers on the integrity table's store (our layout), "
        "sorted random conditions, every shard verified beforehand; best of 3"
    )
    columns = ["conditions", "zarr s", "shard index s", "ratio"]
    return Table(title=title, columns=columns, rows=out, note=note), ratio
