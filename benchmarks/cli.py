"""Benchmark of the commands as a user runs them: ``hdt bench cli``.

Every command runs as its own process (the ``hdt`` console script beside this
interpreter), stdout (``--json``) parsed for the stage's own in-process time,
peak resident set read from ``/proc/PID/status`` (``VmHWM``) while it runs.

Commands
    ``--help``, then the chain a user runs: capture (towel, ``coarse`` grid,
    361 conditions at 128 px), ingest, analyze (keep 32), synthesize 512 x 512
    with each method, map (a UV sphere of 204,800 triangles, to a text
    ``.usda`` and to a binary ``.usdc`` asset), bake, render 1024 x 1024 of
    each asset, ``hdt run`` with nothing changed (a
    pipeline whose material is a manifest of 16,129 listed images), and
    ``hdt demo``. Each twice: *first run after install* (``NUMBA_CACHE_DIR`` an
    empty folder of its own, so every kernel the command calls compiles) and
    *warm* (the cache filled by an earlier run). Beside them the stage's own
    time from its summary (in process, the same warm run) and the ratio.
    Targets: ``--help`` <= 0.3 s, synthesize quilt <= 1.5 s, render <= 2 s,
    ``run`` with nothing changed <= 0.5 s, every stage whole process
    <= 1.3 x in process + 0.5 s, and ``hdt demo`` <= 60 s first run, <= 20 s warm.

Synthesis scaling
    ``hdt synthesize`` (default sampled metrics) at 512, 1024, 2048 and 4096
    per method, tileable and not: wall time, synthesis and metrics time from
    the summary, peak RSS. Targets: synthesis time per megapixel at 4096
    within 1.5 x of that at 512; peak RSS at 4096 <= 2 GB; the sampled metrics
    at 512 at most 10 % of the synthesis they score (the command's own timings,
    first kernel loads included in both).

``--quick`` (a slow test): 32 px captures, 64-128 px tiles, a 2,048-triangle
render; no demo and no 16,129-image manifest; first runs only for ``--help``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hdt_pipeline.progress import ProgressFn, report

from . import BenchResult, Table
from .render import uv_sphere, write_obj

METHODS = ("pixel", "quilt", "hybrid")
HELP_TARGET_S = 0.3
QUILT_TARGET_S = 1.5
RENDER_TARGET_S = 2.0
RUN_TARGET_S = 0.5
#: ``hdt demo`` (the stages of ``make demo``): first run after install, and warm
DEMO_FIRST_TARGET_S = 60.0
DEMO_WARM_TARGET_S = 20.0
#: whole process <= OVERHEAD_RATIO x in process + OVERHEAD_S
OVERHEAD_RATIO = 1.3
OVERHEAD_S = 0.5
PER_MP_RATIO = 1.5
#: the default (sampled) metrics may cost at most this share of the synthesis they score
METRICS_SHARE = 0.10
RSS_LIMIT = 2 * 2**30
POLL_S = 0.005
REPO = Path(__file__).resolve().parent.parent


@dataclasses.dataclass(frozen=True)
class Sizes:
    grid: str
    exemplar: int
    keep: int
    tile: int
    render: int
    sphere: tuple[int, int]  # rings, segments
    scaling: tuple[int, ...]
    manifest_grid: str | None  # the `hdt run` manifest (paper127: 16,129 images)
    demo: bool
    first_runs: bool


FULL = Sizes(
    "coarse", 128, 32, 512, 1024, (320, 320), (512, 1024, 2048, 4096), "paper127", True, True
)
QUICK = Sizes("coarse-light", 32, 8, 64, 128, (16, 32), (64, 128), None, False, False)


@dataclasses.dataclass
class Run:
    """One process: wall time, peak RSS, its JSON summary (None without --json)."""

    seconds: float
    peak_rss: int
    summary: dict | None


def hdt_command() -> list[str]:
    """The ``hdt`` console script of this interpreter's environment (or ``-m`` when absent)."""
    script = Path(sys.executable).parent / "hdt"
    return [str(script)] if script.exists() else [sys.executable, "-m", "hdt_pipeline.cli.main"]


def _peak(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def run_hdt(
    args: list, cache: Path, log: Path, json_out: bool = True, cwd: Path | None = None
) -> Run:
    """Run ``hdt ARGS`` as a user would, with numba's cache in ``cache``.

    Raises
    ------
    RuntimeError : the command failed (its stderr is in ``log``).
    """
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    argv = [*hdt_command(), *map(str, args), *(["--json"] if json_out else [])]
    peak = 0
    # stdout to a file, not a pipe: nobody reads a pipe while the command runs (a full one
    # would stall it), and no pipe is left open afterwards
    with open(log, "w") as err, tempfile.TemporaryFile() as stdout:
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            argv, stdin=subprocess.DEVNULL, stdout=stdout, stderr=err, env=env, cwd=cwd
        )
        while proc.poll() is None:
            peak = max(peak, _peak(proc.pid))
            time.sleep(POLL_S)
        seconds = time.perf_counter() - t0
        stdout.seek(0)
        out = stdout.read().decode()
    if proc.returncode != 0:
        raise RuntimeError(f"hdt {args[0]} exited {proc.returncode} (log: {log})")
    return Run(seconds, peak, json.loads(out) if json_out and out.strip() else None)


def stage_seconds(summary: dict | None) -> float | None:
    """The stage's own time from its summary (the keys differ by command)."""
    if not summary:
        return None
    if "timings" in summary:
        return float(sum(summary["timings"].values()))
    if isinstance(summary.get("seconds_total"), int | float):
        return float(summary["seconds_total"])
    sec = summary.get("seconds")
    if isinstance(sec, dict):
        if isinstance(sec.get("total"), int | float):  # the whole of its steps (analyze)
            return float(sec["total"])
        return float(sum(v for v in sec.values() if isinstance(v, int | float)))
    return float(sec) if isinstance(sec, int | float) else None


def _pipeline(path: Path, manifest: Path, mesh: Path) -> Path:
    """A pipeline file whose material is a capture manifest (analysed small, not rendered big)."""
    path.write_text(
        f"""schema = "hdt.pipeline/1"
workdir = "run_out"

[materials.m]
source = "{manifest}"

[materials.m.ingest]
size = 8

[materials.m.analyze]
keep = 16
features = 4
resolution = 8

[materials.m.synthesize]
name = "t"
size = [32, 32]
method = "quilt"
patch = 4
overlap = 2

[scene]
mesh = "{mesh}"
material = "m"

[render]
width = 32
height = 32
"""
    )
    return path


def map_args(mesh: Path, store: Path, out: Path) -> list:
    """``hdt map`` of the benchmark's mesh with the quilt tile, camera in front."""
    return [
        "map",
        mesh,
        "--store",
        store,
        "--synthesis",
        "quilt",
        "--out",
        out,
        "--camera-pos",
        "0,0.6,2.9",
        "--bake-size",
        64,
    ]


def command_table(sz: Sizes, workdir: Path, progress: ProgressFn | None) -> tuple[Table, dict]:
    """Whole process, first run and warm, against the stage's in-process time."""
    warm = workdir / "numba-warm"
    logs = workdir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    cap, store, mesh = workdir / "cap", workdir / "s.hdt", workdir / "sphere.obj"
    asset, exr, png, bake = (workdir / n for n in ("a.usda", "r.exr", "r.png", "bake.exr"))
    write_obj(mesh, *uv_sphere(*sz.sphere, 4.0))
    cushion = REPO / "examples" / "meshes" / "cushion.obj"
    commands: list[tuple[str, list, bool]] = [
        ("--help", ["--help"], False),
        (
            "capture",
            [
                "capture",
                "--material",
                "towel",
                "--grid",
                sz.grid,
                "--size",
                sz.exemplar,
                "--out",
                cap,
            ],
            True,
        ),
        ("ingest", ["ingest", cap, "--out", store], True),
        ("analyze", ["analyze", store, "--keep", sz.keep], True),
    ]
    commands += [
        (f"synthesize {m}", ["synthesize", store, "--size", sz.tile, "--method", m], True)
        for m in METHODS
    ]
    # the same asset as binary USD (crate): a text asset of 200k triangles alone
    # takes 1.5 s to parse
    crate = workdir / "a.usdc"
    size = ["--width", sz.render, "--height", sz.render]
    commands += [
        (label, map_args(mesh, store, out), True)
        for label, out in (("map", asset), ("map (.usdc asset)", crate))
    ]
    commands.append(("bake", ["bake", asset, "--out", bake, "--size", 256], True))
    commands += [
        (label, ["render", a, "--out", exr, "--png", png, *size], True)
        for label, a in (("render", asset), ("render (.usdc asset)", crate))
    ]
    if sz.manifest_grid:
        big = workdir / "manifest"
        run_hdt(
            [
                "capture",
                "--material",
                "towel",
                "--grid",
                sz.manifest_grid,
                "--size",
                8,
                "--format",
                "png",
                "--out",
                big,
            ],
            warm,
            logs / "manifest.log",
        )
        toml = _pipeline(workdir / "run.toml", big / "capture.json", cushion)
        run_hdt(["run", toml], warm, logs / "run-first.log")  # every stage, once
        commands.append(("run (nothing changed)", ["run", toml], True))
    if sz.demo:
        commands.append(("demo", ["demo", "--out", workdir / "demo"], True))
    rows, checks = [], {}
    for i, (label, args, as_json) in enumerate(commands):
        report(progress, i, len(commands), f"cli {label}")
        first = None
        # the demo skips the stages it finds done: each run starts from an empty folder
        fresh_out = workdir / "demo" if label == "demo" else None
        if sz.first_runs or label == "--help":
            fresh = workdir / f"numba-first-{i}"
            shutil.rmtree(fresh, ignore_errors=True)
            if fresh_out:
                shutil.rmtree(fresh_out, ignore_errors=True)
            first = run_hdt(args, fresh, logs / f"{i}-first.log", as_json).seconds
            shutil.rmtree(fresh, ignore_errors=True)
        for step in ("fill", "warm"):  # the first fills the warm cache
            if fresh_out:
                shutil.rmtree(fresh_out, ignore_errors=True)
            w = run_hdt(args, warm, logs / f"{i}-{step}.log", as_json)
        inproc = stage_seconds(w.summary)
        ratio = w.seconds / inproc if inproc else None
        rows.append(
            [
                label,
                first if first is not None else "-",
                w.seconds,
                inproc if inproc is not None else "-",
                ratio if ratio else "-",
                w.peak_rss / 2**20,
            ]
        )
        if label == "--help":
            checks[f"hdt --help <= {HELP_TARGET_S} s warm"] = w.seconds <= HELP_TARGET_S
        elif label.startswith("run"):
            checks[f"hdt run, nothing changed, <= {RUN_TARGET_S} s"] = w.seconds <= RUN_TARGET_S
        elif inproc is not None:
            checks[f"{label}: whole process <= {OVERHEAD_RATIO} x in process + {OVERHEAD_S} s"] = (
                w.seconds <= OVERHEAD_RATIO * inproc + OVERHEAD_S
            )
        if label.startswith("render") and sz is not QUICK:
            checks[f"{label} {sz.render} px <= {RENDER_TARGET_S} s whole process"] = (
                w.seconds <= RENDER_TARGET_S
            )
        if label == "demo":
            checks[f"hdt demo first run <= {DEMO_FIRST_TARGET_S:.0f} s"] = first is not None and (
                first <= DEMO_FIRST_TARGET_S
            )
            checks[f"hdt demo warm <= {DEMO_WARM_TARGET_S:.0f} s"] = w.seconds <= DEMO_WARM_TARGET_S
        if label == "synthesize quilt" and sz is not QUICK:
            checks[f"synthesize {sz.tile} quilt <= {QUILT_TARGET_S} s whole process"] = (
                w.seconds <= QUILT_TARGET_S
            )
    table = Table(
        title="cli: each command as a whole process (s), first run after install and warm",
        columns=[
            "command",
            "first run s",
            "warm s",
            "in process s",
            "warm / in process",
            "peak RSS MB",
        ],
        rows=rows,
        note=f"First run: NUMBA_CACHE_DIR an empty folder (every kernel the command calls "
        f"compiles). In process: the stage's own time from its --json summary, same warm run. "
        f"Inputs: towel on {sz.grid} at {sz.exemplar} px, {sz.tile} px tiles, render "
        f"{sz.render} px of {2 * sz.sphere[0] * sz.sphere[1]} triangles.",
    )
    return table, checks


def scaling_table(sz: Sizes, workdir: Path, progress: ProgressFn | None) -> tuple[Table, dict]:
    """Time and peak RSS of ``hdt synthesize`` per size, method and tileability."""
    store, warm, logs = workdir / "s.hdt", workdir / "numba-warm", workdir / "logs"
    rows, checks = [], {}
    cases = [(m, t) for m in METHODS for t in (False, True)]
    share: dict[str, float] = {}  # sampled metrics / synthesis at the command table's tile
    for i, (method, tileable) in enumerate(cases):
        per_mp = {}
        for size in sz.scaling:
            report(progress, i, len(cases), f"scaling {method} {size}")
            args = ["synthesize", store, "--size", size, "--method", method, "--name", "scale"]
            r = run_hdt(
                [*args, *(["--tileable"] if tileable else [])],
                warm,
                logs / f"scale-{method}-{tileable}-{size}.log",
            )
            t = r.summary["timings"]
            mp = size * size / 1e6
            per_mp[size] = t["synthesis_s"] / mp
            if size == sz.tile:
                share[f"{method}{' tileable' if tileable else ''}"] = (
                    t["metrics_s"] / t["synthesis_s"]
                )
            rows.append(
                [
                    method,
                    "yes" if tileable else "no",
                    size,
                    r.seconds,
                    t["synthesis_s"],
                    t["metrics_s"],
                    per_mp[size],
                    r.peak_rss / 2**20,
                ]
            )
        lo, hi = sz.scaling[0], sz.scaling[-1]
        tag = f"{method}{' tileable' if tileable else ''}"
        checks[f"{tag}: synthesis s/MP at {hi} within {PER_MP_RATIO} x of {lo}"] = (
            per_mp[hi] <= PER_MP_RATIO * per_mp[lo]
        )
        checks[f"{tag}: peak RSS at {hi} <= 2 GB"] = rows[-1][-1] * 2**20 <= RSS_LIMIT
    for tag, ratio in share.items():
        checks[f"{tag}: sampled metrics <= {METRICS_SHARE:.0%} of the synthesis at {sz.tile}"] = (
            ratio <= METRICS_SHARE
        )
    table = Table(
        title="cli: synthesis scaling (hdt synthesize, default sampled metrics, whole process)",
        columns=[
            "method",
            "tileable",
            "size",
            "wall s",
            "synthesis s",
            "metrics s",
            "synthesis s/MP",
            "peak RSS MB",
        ],
        rows=rows,
        note="Exemplar: the command table's store. Peak RSS: VmHWM of the process.",
    )
    return table, checks


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    sz = QUICK if quick else FULL
    commands, checks = command_table(sz, workdir, progress)
    scaling, more = scaling_table(sz, workdir, progress)
    return BenchResult(stage="cli", tables=[commands, scaling], checks={**checks, **more})
