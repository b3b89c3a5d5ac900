"""``hdt bench ingest``: ingest throughput against a plain OpenImageIO read loop.

Full run: the towel captured by ``hdt_pipeline.capture`` on ``paper127`` at 128
px (16,129 half EXR files); ``--quick``: ``coarse`` at 64 px (361 files). The
files are read once first so both contenders find them in the page cache.
Then, in the same run and alternating, best of ``REPEATS`` (3):

- baseline: a plain loop that only opens and decodes every file with
  OpenImageIO (``ImageInput.read_image("float")``), one thread;
- ours: :func:`hdt_pipeline.ingest.ingest` with default parameters (every
  check, decoding in threads, ACEScg conversion, content hashing, the
  float16 store written and committed).

Target (full run): our images/s at least 0.7 x the baseline's; the quick run
reports the ratio only, since at 64 px and 361 files the fixed costs of
creating and committing a store dominate. Also reported: MB/s of
file bytes, peak RSS during the ingest (sampled from /proc), what content
hashing costs compared with the read loop (the reason ``hash_images`` defaults
to "content"), and what each step of ours costs per 1,000 images on one
thread (:func:`_step_costs`): decode, convert + checks, CRC, tile layout,
store write.
"""

from __future__ import annotations

import os
import shutil
import threading
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from hdt_pipeline.colour_names import DEFAULT_WORKING
from hdt_pipeline.hashing import file_checksum
from hdt_pipeline.images import read_image
from hdt_pipeline.ingest.stream import one_oiio_thread
from hdt_pipeline.progress import ProgressFn
from hdt_pipeline.store import StoreWriter, check_store, tile_block

from . import BenchResult, Table

RATIO_TARGET = 0.7
#: Images timed step by step for the note (see :func:`_step_costs`).
COST_IMAGES = 512
REPEATS = {True: 3, False: 3}
MB = 1024 * 1024
COLUMNS = ["", "images", "seconds", "CPU s", "images/s", "MB/s", "peak RSS MB", "RSS increase MB"]


def _rss_bytes() -> int:
    """Resident set size of this process (Linux /proc), 0 where unavailable."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        return 0


class _PeakRss:
    """Samples the RSS every few ms in a thread while the block runs."""

    def __enter__(self) -> _PeakRss:
        self.start = _rss_bytes()
        self.peak = self.start
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.wait(0.005):
            self.peak = max(self.peak, _rss_bytes())

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, _rss_bytes())


def _timed(fn, *args) -> tuple[float, float, object]:
    """(wall seconds, CPU seconds of the whole process, result) of ``fn(*args)``."""
    t, c = time.perf_counter(), time.process_time()
    out = fn(*args)
    return time.perf_counter() - t, time.process_time() - c, out


def _read_loop(files: list[Path]) -> None:
    """Open and decode every file with OpenImageIO, one after another."""
    for f in files:
        inp = oiio.ImageInput.open(str(f))
        inp.read_image("float")
        inp.close()


def _hash_loop(files: list[Path]) -> None:
    for f in files:
        file_checksum(f)


def _step_costs(cap_dir: Path, workdir: Path) -> dict[str, float]:
    """CPU seconds per 1,000 images of each step of our ingest, one thread, first COST_IMAGES.

    The steps of the half fast path as :mod:`hdt_pipeline.ingest.stage` runs them:
    decode (OpenImageIO, as half; one OIIO thread, so that this thread's clock
    holds all of its CPU), convert + checks (:func:`halfpath.half_to_half` by the
    kernels a large ingest takes: NaN/Inf, matrix, half range), CRC-32C of the file,
    the tile layout of each batch (:func:`store.tile_block`); then, in wall seconds,
    the store (gathering the shards, writing, committing).
    """
    from hdt_pipeline.ingest.containers import Images
    from hdt_pipeline.ingest.halfpath import half_ops, half_to_half
    from hdt_pipeline.ingest.manifest import load_capture
    from hdt_pipeline.ingest.params import IngestParams
    from hdt_pipeline.ingest.stage import MAX_BATCH, _config
    from hdt_pipeline.ingest.validate import plan

    capture = load_capture(cap_dir)
    entries = capture.entries[:COST_IMAGES]
    with Images(capture) as images:
        checked = plan(capture, _config(capture, IngestParams()), DEFAULT_WORKING, images)
    src, config = checked.colorspaces[0], checked.config
    steps = ("decode", "convert + checks", "CRC-32C", "tile layout", "store write")
    cost = dict.fromkeys(steps, 0.0)
    block = np.zeros((len(entries), *checked.shape), np.float16)
    block.fill(0)  # fault the pages in before timing
    with one_oiio_thread():  # the decode's CPU all in this thread's clock
        for e, out in zip(entries, block, strict=True):
            t0 = time.thread_time()
            pixels = read_image(e.file, keep_half=True)
            t1 = time.thread_time()
            half_to_half(pixels, config, src, checked.working, out, half_ops(True))
            t2 = time.thread_time()
            file_checksum(e.file)
            for key, dt in zip(cost, (t1 - t0, t2 - t1, time.thread_time() - t2), strict=False):
                cost[key] += dt
    path = workdir / "costs.hdt"
    attrs = {"colorspace": {"config": config, "input": [src], "working": checked.working}}
    attrs |= {"source": {}, "grid": "manifest"}
    attrs["provenance"] = {"stage": "ingest", "params": {}, "inputs": {}}
    conditions = checked.conditions[: len(entries)]
    with StoreWriter(path, conditions, checked.shape, attrs, "float16", True) as writer:
        t = time.thread_time()
        tiles = [
            tile_block(block[s : s + MAX_BATCH], writer.chunks[1:3], writer.dtype)
            for s in range(0, len(entries), MAX_BATCH)
        ]
        cost["tile layout"] = time.thread_time() - t
        t = time.perf_counter()
        for s, part in zip(range(0, len(entries), MAX_BATCH), tiles, strict=True):
            writer.write_tiles(s, part)
        writer.commit()
        cost["store write"] = time.perf_counter() - t
    shutil.rmtree(path, ignore_errors=True)
    return {k: v * 1000 / len(entries) for k, v in cost.items()}


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    from hdt_pipeline.capture import CaptureParams, capture
    from hdt_pipeline.ingest import IngestParams, ingest
    from hdt_pipeline.ingest.manifest import load_capture

    grid_name, size = ("coarse", 64) if quick else ("paper127", 128)
    cap_dir = workdir / f"towel-{grid_name}-{size}"
    if not (cap_dir / "capture.json").is_file():
        capture(CaptureParams("towel", grid_name, size, "exr", 0), cap_dir, progress)
    files = [e.file for e in load_capture(cap_dir).entries]
    n = len(files)
    file_mb = sum(f.stat().st_size for f in files) / MB
    for f in files:  # warm the page cache for both contenders
        f.read_bytes()
    store = workdir / "bench.hdt"
    base: list[tuple[float, float]] = []
    ours: list[tuple[float, float]] = []
    peak = growth = 0
    summary: dict = {}
    for _ in range(REPEATS[quick]):
        base.append(_timed(_read_loop, files)[:2])
        shutil.rmtree(store, ignore_errors=True)  # time the ingest, not removing the last one
        with _PeakRss() as rss:
            wall, cpu, summary = _timed(ingest, cap_dir, store, IngestParams(), progress)
            ours.append((wall, cpu))
        peak, growth = max(peak, rss.peak), max(growth, rss.peak - rss.start)
    hash_s = _timed(_hash_loop, files)[0]
    steps = _step_costs(cap_dir, workdir)
    store_ok = check_store(store) == []
    shutil.rmtree(store, ignore_errors=True)
    (base_s, base_cpu), (ours_s, ours_cpu) = min(base), min(ours)
    ratio = base_s / ours_s
    decoded_mb = n * size * size * 3 * 4 / MB
    rss_mb = [round(peak / MB, 1), round(growth / MB, 1)]
    rows = [
        ["plain OIIO read loop (1 thread)", n, base_s, base_cpu, n / base_s, file_mb / base_s],
        [f"hdt ingest ({summary['threads']} threads)", n, ours_s, ours_cpu, n / ours_s],
    ]
    rows[0] += ["", ""]
    rows[1] += [file_mb / ours_s, *rss_mb]
    table = Table(
        title=f"ingest throughput: towel {grid_name} at {size} px, half EXR",
        columns=COLUMNS,
        rows=rows,
        note=(
            f"ratio ours/baseline = {ratio:.2f} (target >= {RATIO_TARGET}); best of "
            f"{REPEATS[quick]}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} "
            f"cores; {file_mb:.1f} MB of files, {decoded_mb:.0f} MB decoded as float32; "
            f"CRC-32C of every file alone takes {hash_s:.3f} s "
            f"({100 * hash_s / base_s:.0f} % of the read loop); checks before writing took "
            f"{summary['check_seconds']:.3f} s; our steps per 1,000 images on one thread "
            f"(first {min(n, COST_IMAGES)}): "
            + ", ".join(f"{k} {v:.3f} s" for k, v in steps.items())
            + f" (the read loop: {1000 * base_s / n:.3f} s)"
        ),
    )
    checks = {"the ingested store passes check_store": store_ok}
    if not quick:  # at 64 px the fixed costs (store creation and commit) dominate
        checks[f"ingest throughput >= {RATIO_TARGET} x plain OIIO read loop"] = (
            ratio >= RATIO_TARGET
        )
        checks["peak RSS increase < 10 % of the decoded data"] = growth < 0.1 * decoded_mb * MB
    return BenchResult(stage="ingest", tables=[table], checks=checks)
