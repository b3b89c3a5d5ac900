"""``hdt bake ASSET --out TEX.exr``: the BTF the asset's camera and lights see, in UV space."""

from __future__ import annotations

import argparse

from .context import Context
from .options import add_options, build


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..mapping.params import BakeParams

    p.add_argument("asset", help="an asset written by `hdt map`")
    p.add_argument("--out", required=True, help="the texture to write (.exr or .tif)")
    add_options(p, BakeParams)


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..asset.prefetch import prefetch
    from ..mapping.params import BakeParams

    params = build(BakeParams, args)
    prefetch(args.asset)  # parsed while the bake's modules import
    from ..mapping import bake_asset

    summary = bake_asset(args.asset, params, args.out, ctx.progress("bake"))
    ctx.info(f"wrote {summary['texture']} ({summary['width']}x{summary['height']})")
    return summary
