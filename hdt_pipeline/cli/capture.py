"""``hdt capture --material NAME --grid GRID --size N --out DIR [--format exr|png] [--seed S]``."""

from __future__ import annotations

import argparse
from pathlib import Path

from .context import Context


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--material", required=True, help="towel, weave or leather")
    p.add_argument(
        "--grid", default="paper127", help="grid name, e.g. paper127, coarse, ubo81-light"
    )
    p.add_argument("--size", type=int, default=128, help="image size in pixels (8..1024)")
    p.add_argument("--out", type=Path, required=True, help="capture directory to create")
    p.add_argument(
        "--format", dest="fmt", default="exr", help="exr (half, linear) or png (16-bit sRGB)"
    )
    p.add_argument("--seed", type=int, default=0, help="varies the pattern's random details")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..capture import capture

    summary = capture(
        args.material,
        args.grid,
        args.size,
        args.out,
        fmt=args.fmt,
        seed=args.seed,
        progress=ctx.progress("capture"),
    )
    ctx.info(
        f"wrote {summary['conditions']} images of {summary['material']} to {summary['out']} "
        f"in {summary['seconds']:.1f} s ({summary['conditions_per_second']:.0f} conditions/s)"
    )
    return summary
