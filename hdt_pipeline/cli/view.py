"""``hdt view STORE_OR_ASSET --out view.html [--budget N] [--map-size N] [--synthesis NAME]``.

The options besides the output are the fields of
:class:`~hdt_pipeline.viewer.ViewParams`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .context import Context
from .options import add_options, build


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..viewer.params import ViewParams

    p.add_argument("source", type=Path, help="a store (with analysis and synthesis) or an asset")
    p.add_argument("--out", type=Path, required=True, help="the HTML page to write")
    add_options(p, ViewParams)


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..viewer import ViewParams, write_viewer

    summary = write_viewer(args.source, args.out, build(ViewParams, args), ctx.progress("view"))
    ctx.info(
        f"wrote {summary['out']} ({summary['bytes'] / 1e6:.1f} MB): {summary['conditions_held']} "
        f"of {summary['conditions_total']} conditions, "
        f"{summary['light_directions_dropped']} light directions dropped"
    )
    return summary
