"""``hdt package ASSET --out ASSET.usdz``: the asset and its baked texture in one file."""

from __future__ import annotations

import argparse

from .context import Context


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("asset", help="an asset written by `hdt map`")
    p.add_argument("--out", required=True, help="the .usdz to write")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..mapping import package_asset

    summary = package_asset(args.asset, args.out)
    ctx.info(f"wrote {summary['usdz']} ({', '.join(summary['files'])})")
    return summary
