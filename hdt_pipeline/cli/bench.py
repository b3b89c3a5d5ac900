"""``hdt bench [STAGE...] [--quick] [--json] [--workdir DIR]``: stage benchmarks.

A thin entry point: the benchmarks are the repository's top-level ``benchmarks``
package, not part of ``hdt_pipeline`` nor of its wheel. A checkout installed
with ``pip install -e '.[bench]'`` has it on ``sys.path`` (the editable install
adds the repository root) and the peer tools it runs against.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import tempfile
from pathlib import Path
from types import ModuleType

from ..errors import NotImplementedStage
from .context import Context

#: How to get the benchmarks where they are not on ``sys.path``.
HOW_TO_GET = "run it from a clone of the repository installed with pip install -e '.[bench]'"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("stages", nargs="*", metavar="STAGE", help="stages to benchmark (default: all)")
    p.add_argument("--quick", action="store_true", help="small sizes: a smoke run in seconds")
    p.add_argument("--workdir", type=Path, help="keep inputs and plots here (default: a temp dir)")
    p.add_argument("--markdown", type=Path, help="also write the results as Markdown here")


def find_benchmarks() -> ModuleType:
    """The ``benchmarks`` package of the repository (not an unrelated one of that name).

    Raises
    ------
    NotImplementedStage : no such package on ``sys.path``, or one that is not ours.
    """
    try:
        found = importlib.import_module("benchmarks")
    except ModuleNotFoundError as exc:
        if exc.name != "benchmarks":
            raise
        raise NotImplementedStage(
            f"hdt bench: the benchmarks are not installed (they are not in the wheel): {HOW_TO_GET}"
        ) from None
    if not hasattr(found, "run_benchmarks"):
        where = ", ".join(getattr(found, "__path__", [])) or getattr(found, "__file__", "?")
        raise NotImplementedStage(
            f"hdt bench: {where} is another package named 'benchmarks': {HOW_TO_GET}"
        )
    return found


def run(args: argparse.Namespace, ctx: Context) -> dict:
    bench = find_benchmarks()
    with tempfile.TemporaryDirectory(prefix="hdt-bench-") as tmp:
        workdir = args.workdir or Path(tmp)
        results = bench.run_benchmarks(args.stages, args.quick, workdir, ctx.progress("bench"))
        if not ctx.json:
            for r in results:
                for t in r.tables:
                    sys.stderr.write(bench.format_table(t) + "\n")
                for k, ok in r.checks.items():
                    sys.stderr.write(f"{'PASS' if ok else 'FAIL'} {r.stage}: {k}\n")
        if args.markdown:
            command = "hdt bench " + " ".join([*args.stages, *(["--quick"] if args.quick else [])])
            results_json = [r.to_json() for r in results]
            args.markdown.write_text(
                bench.to_markdown(results_json, command.strip(), bench.machine_line())
            )
        if ctx.json:
            return {"quick": args.quick, "results": [r.to_json() for r in results]}
        checks = [ok for r in results for ok in r.checks.values()]
        return {
            "stages": [r.stage for r in results],
            "checks_passed": f"{sum(checks)}/{len(checks)}",
        }
