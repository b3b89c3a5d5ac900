"""``hdt export STORE --condition C --out FILE``: one condition out as a tagged image;
``hdt export STORE --format btf --components K | --max-error E --out F.btf``: the
whole store as a factorized UBO2014 file.

The options besides ``--out`` are the fields of :class:`~hdt_pipeline.export.ExportParams`,
and ``--scheduler`` (:class:`~hdt_pipeline.compute.ComputeParams`: where the
factorization's passes run).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .args import condition
from .context import Context
from .options import add_options, build, field_help


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..compute.params import ComputeParams
    from ..export import ExportParams

    p.add_argument("store", type=Path, help="the STORE.hdt")
    p.add_argument("--condition", help=field_help(ExportParams, "condition"))
    p.add_argument(
        "--out", type=Path, required=True, help="image file: .exr .hdr .png .tif .jpg; or F.btf"
    )
    add_options(p, ExportParams)
    add_options(p, ComputeParams)


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..compute import ComputeParams, session
    from ..export import ExportParams, export

    given = None if args.condition is None else condition("--condition", args.condition)
    params = build(ExportParams, args, condition=given)
    with session(build(ComputeParams, args) if params.format == "btf" else None):
        summary = export(args.store, params, args.out, ctx.progress("export"))
    if params.format == "btf":
        ctx.info(
            f"wrote {summary['n_conditions']} conditions as {summary['path']} "
            f"(K = {', '.join(map(str, summary['components']))}, "
            f"{summary['compression_ratio']}:1 against float16)"
        )
    else:
        ctx.info(
            f"wrote condition {summary['condition']} ({summary['colorspace']}, "
            f"{summary['bit_depth']}) to {summary['file']}"
        )
    return summary
