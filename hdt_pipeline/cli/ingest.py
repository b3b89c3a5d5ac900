"""``hdt ingest SOURCE --out STORE.hdt``: captures into a store (see hdt_pipeline.ingest).

The options besides ``--out`` are the fields of
:class:`~hdt_pipeline.ingest.IngestParams`, and ``--scheduler``
(:class:`~hdt_pipeline.compute.ComputeParams`: where the decoding runs).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .context import Context
from .options import add_options, build


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..compute.params import ComputeParams
    from ..ingest.params import IngestParams

    p.add_argument(
        "source",
        type=Path,
        help="capture.json, a folder holding one, a folder of Bonn-named images "
        "tl{theta_light}_pl{phi_light}_tv{theta_view}_pv{phi_view}.{ext} (degrees), a "
        "UBO2003 / ATRIUM .zip (read in place) or a UBO2014 .btf",
    )
    p.add_argument("--out", type=Path, required=True, help="the STORE.hdt to write")
    add_options(p, IngestParams)
    add_options(p, ComputeParams)


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..compute import ComputeParams, session
    from ..ingest import IngestParams, ingest

    params = build(IngestParams, args)
    with session(build(ComputeParams, args)):
        summary = ingest(args.source, args.out, params, ctx.progress("ingest"))
    ctx.info(
        f"ingested {summary['conditions']} images into {summary['store']} "
        f"({summary['seconds']:.1f} s, {summary['images_per_s']} images/s)"
    )
    return summary
