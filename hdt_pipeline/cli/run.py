"""``hdt run PIPELINE.toml [--force STAGE] [--workdir DIR]``: run a pipeline file."""

from __future__ import annotations

import argparse
from pathlib import Path

from .context import Context


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("pipeline", type=Path, help="the pipeline file (TOML, schema hdt.pipeline/1)")
    p.add_argument("--force", metavar="STAGE", help="rerun from this stage kind on")
    p.add_argument("--workdir", type=Path, help="outputs here instead of the file's workdir")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..compute import session
    from ..pipeline.config import load_pipeline
    from ..pipeline.runner import run_plan
    from ..pipeline.stages import STAGE_ADAPTERS

    plan = load_pipeline(args.pipeline, args.workdir)
    with session(plan.compute):
        result = run_plan(plan, STAGE_ADAPTERS, args.force, ctx.progress("run"), ctx.info)
    return {"workdir": str(plan.workdir), **result}
