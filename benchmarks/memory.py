"""Peak memory of ingest, analysis and rendering, against the size of the data.

Each stage runs as its own ``hdt`` subprocess, through :func:`child_main`,
which runs the CLI and then reports the process's ``VmHWM`` (peak resident
set of its address space, from ``/proc/self/status``). ``ru_maxrss`` from
``wait4`` or ``RUSAGE_CHILDREN`` would not do: Linux carries the parent's
high-water mark over into a child at ``exec``, so every child would count at
least this (large) benchmark process.

The captures are the procedural towel at one image size on grids of growing
condition counts (full run: ``coarse`` 361, ``medium`` 3,025 and ``paper127``
16,129 conditions at 128 px; ``--quick``: 19, 55 and 361 conditions at 16 px).
Per stage, the largest rise of the peak between consecutive runs (less
:data:`NOISE_BYTES` of allocator and library noise, which dominates the tiny
quick run) per extra condition is the memory an extra condition costs; it is
compared with the bytes one condition occupies in the store (``H x W x C``
half floats), against the per-stage multiples of :data:`LIMITS`. A
least-squares line is shown too, but a bump in the middle would hide in it.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from hdt_pipeline.errors import HdtError
from hdt_pipeline.progress import ProgressFn, report

from . import BenchResult, Table

#: (grid, image size) of each run, smallest first.
FULL_RUNS = (("coarse", 128), ("medium", 128), ("paper127", 128))
QUICK_RUNS = (("coarse-light", 16), ("medium-light", 16), ("coarse", 16))
MEASURED = ("ingest", "analyze", "render")
#: extra memory per extra condition allowed, as a multiple of one condition's store bytes:
#: ingest streams (a bounded window of images); analysis holds a 64 x 64 tile of every
#: condition in float32, twice (prefetch), and the kept half of the conditions in float32;
#: render holds the conditions it reads (a few percent of them) in float32
LIMITS = {"ingest": 0.1, "analyze": 2.5, "render": 0.25}
#: rise of the peak between two runs that counts as none (allocator and library noise)
NOISE_BYTES = 64 * 1024 * 1024
RENDER_SIZE = 128
MB = 1024.0 * 1024.0
#: environment variable naming the file :func:`child_main` writes the peak to
REPORT_ENV = "HDT_MEMORY_REPORT"


@dataclasses.dataclass(frozen=True)
class Measured:
    """One subprocess: its peak resident set (bytes) and wall time (s)."""

    peak_rss: int
    seconds: float


def peak_rss_self() -> int:
    """This process's peak resident set since its ``exec``, bytes (``VmHWM``)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    raise HdtError("no VmHWM in /proc/self/status: peak memory needs Linux")


def child_main() -> None:
    """Run ``hdt`` with ``sys.argv[1:]``, then write the peak RSS to ``$HDT_MEMORY_REPORT``."""
    from hdt_pipeline.cli.main import main

    try:
        code = main(sys.argv[1:])
    except SystemExit as exc:  # argparse: --help, --version, usage errors
        code = exc.code
    Path(os.environ[REPORT_ENV]).write_text(str(peak_rss_self()))
    raise SystemExit(code)


def measure(args: list, log: Path) -> Measured:
    """Run ``hdt ARGS`` in a subprocess (output to ``log``); its peak RSS and wall time.

    Raises
    ------
    HdtError : the command failed (its output is in ``log``).
    """
    peak_file = log.with_suffix(".peak")
    code = "from benchmarks.memory import child_main; child_main()"
    env = {**os.environ, REPORT_ENV: str(peak_file)}
    t0 = time.perf_counter()
    with open(log, "w") as out:
        proc = subprocess.run(
            [sys.executable, "-c", code, *map(str, args)],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
            check=False,
        )
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        tail = log.read_text(errors="replace").strip().splitlines()[-1:]
        raise HdtError(f"hdt {args[0]} exited {proc.returncode}: {' '.join(tail)} (log: {log})")
    return Measured(peak_rss=int(peak_file.read_text()), seconds=seconds)


def run_one(grid_name: str, size: int, workdir: Path) -> dict:
    """Capture one grid, then measure its ingest, analysis and render.

    The store is always ``workdir/store.hdt`` (replaced by each run), so that
    the asset mapped once (``workdir/asset.usda``, a 2,048-triangle cushion)
    renders every store. The capture is deleted after ingest.

    Returns
    -------
    dict : conditions, data_bytes (the store's texels), and a :class:`Measured` per stage.
    """
    from hdt_pipeline.mapping.cushion import cushion_mesh, write_obj
    from hdt_pipeline.store import open_store

    capture, store, asset = workdir / "capture", workdir / "store.hdt", workdir / "asset.usda"
    shutil.rmtree(capture, ignore_errors=True)
    logs = workdir / "logs"
    logs.mkdir(exist_ok=True)
    tag = f"{grid_name}-{size}"
    measure(
        ["capture", "--material", "towel", "--grid", grid_name, "--size", size, "--out", capture],
        logs / f"{tag}-capture.log",
    )
    out = {"ingest": measure(["ingest", capture, "--out", store], logs / f"{tag}-ingest.log")}
    shutil.rmtree(capture)
    out["analyze"] = measure(["analyze", store], logs / f"{tag}-analyze.log")
    if not asset.exists():
        mesh = workdir / "cushion.obj"
        write_obj(mesh, cushion_mesh(segments=16))
        view = ["--camera-pos", "0.5,0.45,0.9", "--light-dir=-0.4,1,0.8", "--bake-size", "16"]
        measure(
            ["map", mesh, "--store", store, "--synthesis", "none", "--out", asset, *view],
            logs / "map.log",
        )
    render_size = ["--width", RENDER_SIZE, "--height", RENDER_SIZE]
    out["render"] = measure(
        ["render", asset, "--out", workdir / "render.exr", *render_size],
        logs / f"{tag}-render.log",
    )
    opened = open_store(store)
    h, w, c = opened.shape
    itemsize = np.dtype(opened.dtype).itemsize
    return {"conditions": opened.n, "data_bytes": opened.n * h * w * c * itemsize, **out}


def slope(conditions: list[int], values: list[float]) -> tuple[float, float]:
    """Least-squares line ``value = a + b * conditions``: returns (a, b)."""
    b, a = np.polyfit(np.asarray(conditions, float), np.asarray(values, float), 1)
    return float(a), float(b)


def worst_step(conditions: list[int], peaks: list[float], noise: float) -> float:
    """Largest rise of ``peaks`` between consecutive runs, less ``noise``, per extra condition."""
    steps = [
        max(0.0, (p1 - p0) - noise) / (n1 - n0)
        for n0, n1, p0, p1 in zip(conditions, conditions[1:], peaks, peaks[1:], strict=False)
    ]
    return max(steps)


def _plot(rows: list[dict], out: Path) -> Path:
    fig = Figure(figsize=(7.5, 4.0), dpi=100)
    ax = fig.add_subplot(1, 1, 1)
    n = [r["conditions"] for r in rows]
    for stage, marker in zip(MEASURED, "osd", strict=True):
        ax.plot(n, [r[stage].peak_rss / MB for r in rows], marker=marker, label=f"{stage} peak RSS")
    ax.plot(n, [r["data_bytes"] / MB for r in rows], "k--", label="store texels (data)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(n, [str(v) for v in n])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("conditions")
    ax.set_ylabel("MB")
    ax.set_title("Peak memory of each stage against the data size")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    fig.tight_layout()
    fig.savefig(out)
    return out


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    runs = QUICK_RUNS if quick else FULL_RUNS
    rows = []
    for i, (grid_name, size) in enumerate(runs):
        report(progress, i, len(runs), f"{grid_name} {size} px")
        rows.append(run_one(grid_name, size, workdir))
    report(progress, len(runs), len(runs), "done")
    size = runs[0][1]
    per_condition = rows[-1]["data_bytes"] / rows[-1]["conditions"]
    table = Table(
        title=f"Peak RSS per stage ({size} px captures, subprocesses)",
        columns=[
            "conditions",
            "data MB",
            *(f"{s} MB" for s in MEASURED),
            *(f"{s} s" for s in MEASURED),
        ],
        rows=[
            [r["conditions"], r["data_bytes"] / MB]
            + [r[s].peak_rss / MB for s in MEASURED]
            + [r[s].seconds for s in MEASURED]
            for r in rows
        ],
        note="data = the store's texels (n x H x W x C float16); RSS includes the interpreter and"
        " its libraries.",
    )
    fit_rows, checks = [], {}
    n = [r["conditions"] for r in rows]
    for stage in MEASURED:
        peaks = [r[stage].peak_rss for r in rows]
        a, b = slope(n, peaks)
        worst = worst_step(n, peaks, NOISE_BYTES)
        limit = LIMITS[stage]
        fit_rows.append([stage, a / MB, b / 1024.0, worst / 1024.0, worst / per_condition, limit])
        checks[f"{stage}: memory per extra condition <= {limit:g} x its store bytes"] = (
            worst <= limit * per_condition
        )
    fits = Table(
        title="Growth of the peak with the number of conditions",
        columns=[
            "stage",
            "fit a MB",
            "fit b KB/condition",
            "worst step KB/condition",
            "worst step / store bytes per condition",
            "limit",
        ],
        rows=fit_rows,
        note=f"fit: least squares peak = a + b x conditions. worst step: the largest rise of the"
        f" peak between consecutive runs, less {NOISE_BYTES / MB:.0f} MB of noise, per extra"
        f" condition (a bump the fit would smooth over counts). One condition is"
        f" {per_condition / 1024:.1f} KB in the store.",
    )
    plot = _plot(rows, workdir / "memory.png")
    return BenchResult(stage="memory", tables=[table, fits], checks=checks, plots=[str(plot)])
