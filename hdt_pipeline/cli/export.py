"""``hdt export STORE --condition C --out FILE``: one condition out as a tagged image.

The options besides ``--out`` are the fields of :class:`~hdt_pipeline.export.ExportParams`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .args import condition
from .context import Context
from .options import add_options, build, field_help


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..export import ExportParams

    p.add_argument("store", type=Path, help="the STORE.hdt")
    p.add_argument("--condition", required=True, help=field_help(ExportParams, "condition"))
    p.add_argument("--out", type=Path, required=True, help="image file: .exr .hdr .png .tif .jpg")
    add_options(p, ExportParams)


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..export import ExportParams, export

    params = build(ExportParams, args, condition=condition("--condition", args.condition))
    summary = export(args.store, params, args.out)
    ctx.info(
        f"wrote condition {summary['condition']} ({summary['colorspace']}, "
        f"{summary['bit_depth']}) to {summary['file']}"
    )
    return summary
