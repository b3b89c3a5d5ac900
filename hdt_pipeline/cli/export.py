"""``hdt export STORE --condition C --out FILE``: one condition out as a tagged image."""

from __future__ import annotations

import argparse
from pathlib import Path

from .args import condition
from .context import Context


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("store", type=Path, help="the STORE.hdt")
    p.add_argument(
        "--condition",
        required=True,
        help="condition index, or theta_v,phi_v,theta_l,phi_l in degrees (exact match)",
    )
    p.add_argument("--out", type=Path, required=True, help="image file: .exr .hdr .png .tif .jpg")
    p.add_argument(
        "--colorspace",
        help="OCIO colour space of the file (default: the working space for float files, "
        "sRGB Encoded Rec.709 (sRGB) for 8/16-bit files)",
    )
    p.add_argument("--synthesis", help="export the tile of this synthesis (default: the exemplar)")
    p.add_argument(
        "--bit-depth",
        help="file pixel type: half, float, uint8, uint16 (default: by extension; "
        "exr half, hdr float, png/tif uint16, jpg uint8)",
    )


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..export import ExportParams, export
    from ..store import open_store

    spec = condition("--condition", args.condition, open_store(args.store).n)
    params = ExportParams(
        colorspace=args.colorspace, synthesis=args.synthesis, bit_depth=args.bit_depth
    )
    summary = export(args.store, spec, args.out, params)
    ctx.info(
        f"wrote condition {summary['condition']} ({summary['colorspace']}, "
        f"{summary['bit_depth']}) to {summary['file']}"
    )
    return summary
