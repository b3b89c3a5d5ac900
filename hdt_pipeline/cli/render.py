"""``hdt render ASSET --out IMAGE.exr [--png IMAGE.png] [--width W --height H]
[--interp nearest|idw|barycentric] [--angles vertex|pixel] [--time T | --frames A:B]
[--scheduler SPEC]``.

The options besides the outputs are the fields of
:class:`~hdt_pipeline.render.RenderParams`; ``--frames`` renders a sequence,
one task per frame on the engine ``--scheduler`` names (a single frame runs
in process)
(:mod:`hdt_pipeline.render.sequence`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .context import Context
from .options import add_options, build


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..compute.params import ComputeParams
    from ..render.params import RenderParams

    p.add_argument("asset", type=Path, help="the USD asset written by `hdt map`")
    p.add_argument("--out", type=Path, required=True, help="output EXR (working colour space)")
    p.add_argument("--png", type=Path, help="also write an 8-bit PNG through the display/view")
    add_options(p, RenderParams)
    p.add_argument(
        "--frames",
        metavar="A:B[:STEP]",
        help="render the time codes A..B (B included), one task per frame, to OUT.####.exr "
        "(and PNG.####.png)",
    )
    add_options(p, ComputeParams)


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..asset.prefetch import prefetch
    from ..compute.params import ComputeParams
    from ..render.params import RenderParams

    params = build(RenderParams, args)
    compute = build(ComputeParams, args)
    if args.frames is None:
        prefetch(args.asset)  # parsed while the renderer's modules import
    from ..compute import session
    from ..errors import ParameterError
    from ..render import render

    if args.frames is not None:
        from ..render.sequence import parse_frames, render_sequence

        if params.time is not None:
            raise ParameterError("frames", "give --time or --frames, not both")
        frames = parse_frames(args.frames)
        with session(compute):
            summary = render_sequence(
                args.asset, params, frames, args.out, args.png, ctx.progress("render")
            )
        ctx.info(f"rendered {len(frames)} frames in {summary['seconds_total']:.2f} s")
        return summary
    summary = render(args.asset, params, args.out, args.png, ctx.progress("render"))
    ctx.info(
        f"rendered {summary['pixels_covered']} pixels, read {summary['conditions_read']} of "
        f"{summary['conditions_total']} conditions in {summary['seconds_total']:.2f} s"
    )
    return summary
