"""``hdt capture --material NAME --grid GRID --size N --out DIR [--format exr|png] [--seed S]``.

The options besides ``--out`` are the fields of
:class:`~hdt_pipeline.capture.CaptureParams`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .context import Context
from .options import add_options, build


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..capture.params import CaptureParams

    add_options(p, CaptureParams)
    p.add_argument("--out", type=Path, required=True, help="capture directory to create")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..capture import CaptureParams, capture

    summary = capture(build(CaptureParams, args), args.out, ctx.progress("capture"))
    ctx.info(
        f"wrote {summary['conditions']} images of {summary['material']} to {summary['out']} "
        f"in {summary['seconds']:.1f} s ({summary['conditions_per_second']:.0f} conditions/s)"
    )
    return summary
