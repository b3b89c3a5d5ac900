"""Benchmarks of every stage, time against error: ``hdt bench [STAGE...]``.

Each stage's benchmark is a module registered in :data:`BENCHMARKS` with a
function ``run(quick: bool, workdir: Path, progress) -> BenchResult``. Speed
targets are judged as ratios measured in the same run (ours against a
baseline or a peer), never against wall-clock constants alone: the machines
are shared and noisy.
"""

from __future__ import annotations

import dataclasses
import importlib
import time
from pathlib import Path
from typing import Any

from hdt_pipeline.errors import NotImplementedStage, ParameterError
from hdt_pipeline.progress import ProgressFn

#: stage -> module holding its ``run``. The single place benchmarks are registered.
BENCHMARKS: dict[str, str] = {
    "store": "benchmarks.store",
    "capture": "benchmarks.capture",
    "ingest": "benchmarks.ingest",
    "analyze": "benchmarks.analyze",
    "synthesize": "benchmarks.synthesize",
    "map": "benchmarks.map",
    "render": "benchmarks.render",
    "memory": "benchmarks.memory",
    "formats": "benchmarks.formats",
    "scale": "benchmarks.scale",
    "blender": "benchmarks.blender",
    "cli": "benchmarks.cli",
    "view": "benchmarks.view",
}


def best_time(fn, repeats: int = 3) -> float:
    """The least wall time of ``repeats`` calls of ``fn()``, in seconds."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


@dataclasses.dataclass
class Table:
    """One result table: ``rows`` are lists aligned with ``columns``."""

    title: str
    columns: list[str]
    rows: list[list[Any]]
    note: str = ""


@dataclasses.dataclass
class BenchResult:
    """What a stage benchmark returns: tables, target checks, pictures it wrote."""

    stage: str
    tables: list[Table]
    checks: dict[str, bool] = dataclasses.field(default_factory=dict)
    plots: list[str] = dataclasses.field(default_factory=list)

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def run_benchmarks(
    stages: list[str], quick: bool, workdir: Path, progress: ProgressFn | None = None
) -> list[BenchResult]:
    """Run the named stage benchmarks (all when empty) in order."""
    names = stages or list(BENCHMARKS)
    for name in names:
        if name not in BENCHMARKS:
            raise ParameterError(
                "STAGE", f"unknown benchmark {name!r}; expected one of {', '.join(BENCHMARKS)}"
            )
    results = []
    for name in names:
        try:
            mod = importlib.import_module(BENCHMARKS[name])
        except ModuleNotFoundError as exc:
            if exc.name == BENCHMARKS[name]:
                raise NotImplementedStage(f"hdt bench {name}: no benchmark yet") from None
            raise
        stage_dir = workdir / name
        stage_dir.mkdir(parents=True, exist_ok=True)
        results.append(mod.run(quick=quick, workdir=stage_dir, progress=progress))
    return results


def format_table(t: Table) -> str:
    """A Markdown table (used on the terminal and in BENCHMARKS.md)."""

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    lines = [f"### {t.title}", "", "| " + " | ".join(t.columns) + " |"]
    lines.append("|" + "|".join("---" for _ in t.columns) + "|")
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in t.rows]
    if t.note:
        lines += ["", t.note]
    return "\n".join(lines) + "\n"


def machine_line() -> str:
    """One line naming this machine: CPU model, cores, memory, Python (for BENCHMARKS.md)."""
    import os
    import platform

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return f"{cpu}, {os.cpu_count()} cores, {mem:.0f} GiB RAM, Python {platform.python_version()}"


def to_markdown(results: list[dict], command: str, machine: str, notes: str = "") -> str:
    """BENCHMARKS.md text from ``BenchResult.to_json()`` dicts: tables and PASS/FAIL checks."""
    out = [
        "# Benchmarks",
        "",
        f"Produced by `{command}` on {machine}.",
        "",
    ]
    if notes:
        out += [notes, ""]
    for r in results:
        out += [f"## {r['stage']}", ""]
        for t in r["tables"]:
            out.append(format_table(Table(**t)))
        if r["checks"]:
            out += [f"- {'PASS' if ok else 'FAIL'}: {name}" for name, ok in r["checks"].items()]
            out.append("")
        out += [f"![{r['stage']}]({p})" for p in r.get("plots", [])]
    return "\n".join(out).rstrip() + "\n"
