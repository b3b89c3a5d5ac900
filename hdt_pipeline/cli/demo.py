"""``hdt demo --out DIR``: the built-in default end to end (``make demo``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .context import Context


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("demo_out"), help="output folder")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..pipeline.demo import run_demo

    return run_demo(args.out, ctx.progress("demo"), ctx.info)
