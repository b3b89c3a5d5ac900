"""``hdt bench scale``: a UBO2014-sized BTF through ingest and analysis, in process and on Dask.

A procedural ``.btf`` (random rank-16 factors, :func:`benchmarks.formats.write_synthetic_btf`)
is ingested and analysed by ``hdt`` subprocesses with ``--scheduler inprocess``,
``processes:1`` and ``processes:2`` (a local ``dask.distributed`` cluster), at sizes where
the cluster's start-up is not the whole time: ingest on the medium grid (3,025 conditions)
at 128 px, ingest and analysis on the coarse grid (361) at 128 px (``--quick``: the coarse
grid at 64 px). The full run then ingests and analyses (ranking at
50 texels high) the UBO2014-sized one, the UBO2014 grid (`ubo151`, 22,801 conditions) at
400 x 400, in process: the peak RSS, the time and the disk of a real capture's size. Per run:
wall time, the largest peak RSS of any process of the run (client and workers), the
store's size on disk, and whether the store (ingest) and the analysis group are the
in-process run's bytes. Parallel efficiency = t(1 worker) / (2 x t(2 workers)). The
load average of the machine is reported with the timings (it is shared).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from hdt_pipeline import grids
from hdt_pipeline.progress import ProgressFn, report

from . import BenchResult, Table
from .formats import write_synthetic_btf

MB = 1024 * 1024
#: (grid, px, analyse too) of the scaling runs, full and quick, and of the UBO2014-sized run.
SCALING = (("medium", 128, False), ("coarse", 128, True))
QUICK = (("coarse", 64, True),)
UBO_SIZED = ("ubo151", 400)
SCHEDULERS = ("inprocess", "processes:1", "processes:2")
#: Largest peak RSS of any one process (the issue's bound), bytes.
RSS_LIMIT = 4 * 1024**3
#: The peak RSS of a whole process tree: the largest of the waited-for descendants.
TREE = """
import json, resource, sys
from pathlib import Path
from benchmarks.memory import measure
m = measure(sys.argv[2:], Path(sys.argv[1]))
kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
print(json.dumps({"seconds": m.seconds, "peak": max(m.peak_rss, kids)}))
"""


def _measure(args: list, log: Path) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", TREE, str(log), *map(str, args)],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _digest(folder: Path, under: str = "") -> str:
    """One sha256 over every file (relative name and bytes) under ``folder/under``."""
    h = hashlib.sha256()
    root = folder / under if under else folder
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(folder)).encode() + b"\0")
            with open(p, "rb") as f:
                while chunk := f.read(1 << 24):
                    h.update(chunk)
    return h.hexdigest()


def _disk(folder: Path) -> int:
    return sum(p.stat().st_blocks * 512 for p in folder.rglob("*") if p.is_file())


def _load() -> float:
    return os.getloadavg()[0]


def _engines(grid_name: str, px: int, analyse: bool, workdir: Path) -> tuple:
    """Ingest (and analyse) one procedural .btf with every scheduler of :data:`SCHEDULERS`.

    Returns
    -------
    (title, rows, checks, scaling rows)
    """
    src = workdir / "ubo-sized.btf"
    t0 = time.perf_counter()
    btf_bytes = write_synthetic_btf(src, grid_name, px, 16)
    t_write = time.perf_counter() - t0
    logs = workdir / "logs"
    logs.mkdir(exist_ok=True)
    rows, ref, checks = [], {}, {}
    times: dict[tuple[str, str], float] = {}
    for i, sched in enumerate(SCHEDULERS):
        store = workdir / "store.hdt"  # one name: the analysis picture's title names it
        load0 = _load()
        ing = _measure(
            ["ingest", src, "--out", store, "--threads", 2, "--scheduler", sched],
            logs / f"ingest-{i}.log",
        )
        disk = _disk(store)
        ana = (
            _measure(
                ["analyze", store, "--keep", 64, "--method", "adaptive", "--scheduler", sched],
                logs / f"analyze-{i}.log",
            )
            if analyse
            else None
        )
        load1 = _load()
        digests = (
            _digest(store, "texels") + _digest(store, "conditions"),
            _digest(store, "analysis"),
        )
        ref = ref or {"store": digests[0], "analysis": digests[1]}
        same = (digests[0] == ref["store"], digests[1] == ref["analysis"])
        shutil.rmtree(store)
        for stage, m, ok in (("ingest", ing, same[0]), ("analyze", ana, same[1])):
            if m is None:
                continue
            times[(sched, stage)] = m["seconds"]
            load = f"{load0:.1f}-{load1:.1f}"
            rows.append([stage, sched, m["seconds"], m["peak"] / MB, disk / MB, ok, load])
            checks[f"{stage} {sched}: same bytes as inprocess"] = ok
            checks[f"{stage} {sched}: peak RSS <= 4 GB per process"] = m["peak"] <= RSS_LIMIT
    src.unlink()
    eff = []
    for stage in ("ingest", "analyze")[: 1 + analyse]:
        t_in, t1, t2 = (times[(s, stage)] for s in SCHEDULERS)
        eff.append([stage, t_in, t1, t2, t1 / t2, t1 / (2 * t2), t_in / t2])
    title = (
        f"{grid_name} grid, {grids.grid(grid_name).n} conditions x {px} x {px} "
        f"(.btf {btf_bytes / MB:.1f} MB, written in {t_write:.1f} s): whole hdt processes"
    )
    return title, rows, checks, [[f"{grid_name} {px} px", *row] for row in eff]


def ubo_sized(workdir: Path) -> tuple[list, dict]:
    """The UBO2014-sized capture in process: ingest, then analyse ranking at 50 texels high.

    Returns
    -------
    (rows, checks): per stage seconds, peak RSS, store on disk, load; the 4 GB check.
    """
    grid_name, px = UBO_SIZED
    src, store = workdir / "ubo-sized.btf", workdir / "store.hdt"
    write_synthetic_btf(src, grid_name, px, 16)
    logs = workdir / "logs"
    logs.mkdir(exist_ok=True)
    rows, checks = [], {}
    try:
        for stage, args in (
            ("ingest", ["ingest", src, "--out", store, "--threads", 2]),
            ("analyze", ["analyze", store, "--keep", 64, "--resolution", 50]),
        ):
            load0 = _load()
            m = _measure(args, logs / f"ubo-{stage}.log")
            rows.append(
                [
                    stage,
                    m["seconds"],
                    m["peak"] / MB,
                    _disk(store) / 1e9,
                    f"{load0:.1f}-{_load():.1f}",
                ]
            )
            checks[f"UBO2014-sized {stage}: peak RSS <= 4 GB"] = m["peak"] <= RSS_LIMIT
    finally:  # 22 GB: never left behind
        shutil.rmtree(store, ignore_errors=True)
        src.unlink(missing_ok=True)
    return rows, checks


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    tables, checks, eff = [], {}, []
    sizes = QUICK if quick else SCALING
    for i, (grid_name, px, analyse) in enumerate(sizes):
        report(progress, i, len(sizes) + 1, f"{grid_name} {px} px")
        title, rows, size_checks, size_eff = _engines(grid_name, px, analyse, workdir)
        tables.append(
            Table(
                title=title,
                columns=[
                    "stage",
                    "scheduler",
                    "s",
                    "peak RSS MB (largest process)",
                    "store MB on disk",
                    "same bytes",
                    "load avg",
                ],
                rows=rows,
                note="`--threads 2`; ingest stores float16; analyze --keep 64 --method adaptive. "
                "Dask runs include starting the local cluster (about 2-4 s).",
            )
        )
        checks.update({f"{grid_name} {px} px {k}": v for k, v in size_checks.items()})
        eff += size_eff
    tables.append(
        Table(
            title="Scaling (local cluster of worker processes, one thread each)",
            columns=[
                "size",
                "stage",
                "inprocess s",
                "1 worker s",
                "2 workers s",
                "speed-up 1->2",
                "parallel efficiency",
                "inprocess / 2 workers",
            ],
            rows=eff,
        )
    )
    if not quick:
        report(progress, len(sizes), len(sizes) + 1, "UBO2014-sized")
        ubo_rows, ubo_checks = ubo_sized(workdir)
        checks.update(ubo_checks)
        grid_name, px = UBO_SIZED
        tables.append(
            Table(
                title=f"UBO2014-sized: {grid_name} grid, {grids.grid(grid_name).n} conditions x "
                f"{px} x {px}, in process",
                columns=["stage", "s", "peak RSS MB", "store GB on disk", "load avg"],
                rows=ubo_rows,
                note="ingest --threads 2 (float16); analyze --keep 64 --resolution 50",
            )
        )
    report(progress, len(sizes) + 1, len(sizes) + 1, "done")
    return BenchResult(stage="scale", tables=tables, checks=checks)
