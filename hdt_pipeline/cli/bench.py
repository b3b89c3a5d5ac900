"""``hdt bench [STAGE...] [--quick] [--json] [--workdir DIR]``: stage benchmarks."""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from .context import Context


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("stages", nargs="*", metavar="STAGE", help="stages to benchmark (default: all)")
    p.add_argument("--quick", action="store_true", help="small sizes: a smoke run in seconds")
    p.add_argument("--workdir", type=Path, help="keep inputs and plots here (default: a temp dir)")
    p.add_argument("--markdown", type=Path, help="also write the results as Markdown here")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..bench import format_table, machine_line, run_benchmarks, to_markdown

    with tempfile.TemporaryDirectory(prefix="hdt-bench-") as tmp:
        workdir = args.workdir or Path(tmp)
        results = run_benchmarks(args.stages, args.quick, workdir, ctx.progress("bench"))
        if not ctx.json:
            for r in results:
                for t in r.tables:
                    sys.stderr.write(format_table(t) + "\n")
                for k, ok in r.checks.items():
                    sys.stderr.write(f"{'PASS' if ok else 'FAIL'} {r.stage}: {k}\n")
        if args.markdown:
            command = "hdt bench " + " ".join([*args.stages, *(["--quick"] if args.quick else [])])
            args.markdown.write_text(
                to_markdown([r.to_json() for r in results], command.strip(), machine_line())
            )
        if ctx.json:
            return {"quick": args.quick, "results": [r.to_json() for r in results]}
        checks = [ok for r in results for ok in r.checks.values()]
        return {
            "stages": [r.stage for r in results],
            "checks_passed": f"{sum(checks)}/{len(checks)}",
        }
