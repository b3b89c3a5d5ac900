"""``hdt render ASSET --out IMAGE.exr [--png IMAGE.png] [--width W --height H]
[--interp nearest|idw|barycentric] [--angles vertex|pixel] [--time T]``.

The options besides the outputs are the fields of
:class:`~hdt_pipeline.render.RenderParams`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .context import Context
from .options import add_options, build


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..render.params import RenderParams

    p.add_argument("asset", type=Path, help="the USD asset written by `hdt map`")
    p.add_argument("--out", type=Path, required=True, help="output EXR (working colour space)")
    p.add_argument("--png", type=Path, help="also write an 8-bit PNG through the display/view")
    add_options(p, RenderParams)


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..render import RenderParams, render

    params = build(RenderParams, args)
    summary = render(args.asset, params, args.out, args.png, ctx.progress("render"))
    ctx.info(
        f"rendered {summary['pixels_covered']} pixels, read {summary['conditions_read']} of "
        f"{summary['conditions_total']} conditions in {summary['seconds_total']:.2f} s"
    )
    return summary
