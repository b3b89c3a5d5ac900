"""``hdt render ASSET --out IMAGE.exr [--png IMAGE.png] [--width W --height H]
[--interp nearest|idw|barycentric] [--angles vertex|pixel] [--time T]``."""

from __future__ import annotations

import argparse
from pathlib import Path

from .context import Context


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("asset", type=Path, help="the USD asset written by `hdt map`")
    p.add_argument("--out", type=Path, required=True, help="output EXR (working colour space)")
    p.add_argument("--png", type=Path, help="also write an 8-bit PNG through the display/view")
    p.add_argument("--width", type=int, default=512, help="image width in pixels (default 512)")
    p.add_argument("--height", type=int, default=512, help="image height in pixels (default 512)")
    p.add_argument(
        "--interp",
        default="barycentric",
        choices=("nearest", "idw", "barycentric"),
        help="condition interpolation (default barycentric)",
    )
    p.add_argument(
        "--angles",
        default="vertex",
        choices=("vertex", "pixel"),
        help="BTF angles from the per-vertex primvars (default) or per pixel",
    )
    p.add_argument("--time", type=float, help="USD time code (default: the earliest sample)")
    p.add_argument("--display", help="OCIO display of the PNG (default sRGB - Display)")
    p.add_argument("--view", help="OCIO view of the PNG (default ACES 2.0 SDR 100 nits)")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..render import RenderParams, render

    extra = {k: getattr(args, k) for k in ("display", "view") if getattr(args, k) is not None}
    params = RenderParams(
        width=args.width,
        height=args.height,
        interp=args.interp,
        angles=args.angles,
        time=args.time,
        **extra,
    )
    summary = render(args.asset, params, args.out, args.png, ctx.progress("render"))
    ctx.info(
        f"rendered {summary['pixels_covered']} pixels, read {summary['conditions_read']} of "
        f"{summary['conditions_total']} conditions in {summary['seconds_total']:.2f} s"
    )
    return summary
