"""``hdt bake ASSET --out TEX.exr``: the BTF the asset's camera and lights see, in UV space."""

from __future__ import annotations

import argparse

from .context import Context


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("asset", help="an asset written by `hdt map`")
    p.add_argument("--out", required=True, help="the texture to write (.exr or .tif)")
    p.add_argument("--size", type=int, default=1024, help="pixels along the longer side")
    p.add_argument("--time", type=float, help="camera time code (default: the first sample)")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..mapping import bake_asset

    summary = bake_asset(args.asset, args.out, args.size, args.time, ctx.progress("bake"))
    ctx.info(f"wrote {summary['texture']} ({summary['width']}x{summary['height']})")
    return summary
