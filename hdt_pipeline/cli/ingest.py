"""``hdt ingest SOURCE --out STORE.hdt``: captures into a store (see hdt_pipeline.ingest)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .context import Context


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "source",
        type=Path,
        help="capture.json, a folder holding one, or a folder of Bonn-named images "
        "tl{theta_light}_pl{phi_light}_tv{theta_view}_pv{phi_view}.{ext} (degrees)",
    )
    p.add_argument("--out", type=Path, required=True, help="the STORE.hdt to write")
    p.add_argument(
        "--colorspace",
        help="OCIO colour space of the images (required for a folder; overrides the "
        "manifest's capture-wide one)",
    )
    p.add_argument(
        "--working-space", default="ACEScg", help="scene-linear colour space of the store"
    )
    p.add_argument(
        "--ocio-config",
        help="OCIO config URI or file (default: the manifest's, else the built-in "
        "cg-config-v4.0.0; $OCIO is never used)",
    )
    p.add_argument(
        "--size",
        type=int,
        default=0,
        help="resample so the longer side is N pixels (0: keep the capture's size)",
    )
    p.add_argument(
        "--filter",
        default="blackman-harris",
        help="resampling filter: blackman-harris (default), lanczos3, catmull-rom, mitchell, "
        "gaussian, box, triangle",
    )
    p.add_argument("--dtype", default="float16", help="texel type: float16 (default) or float32")
    p.add_argument("--threads", type=int, default=0, help="decoding threads (0: one per core)")
    p.add_argument(
        "--hash",
        dest="hash_images",
        default="content",
        choices=("content", "stat"),
        help="provenance hash of the images: their bytes, or names+sizes+mtimes",
    )


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..ingest import IngestParams, ingest

    params = IngestParams(
        working_space=args.working_space,
        colorspace=args.colorspace,
        ocio_config=args.ocio_config,
        size=args.size,
        filter=args.filter,
        dtype=args.dtype,
        threads=args.threads,
        hash_images=args.hash_images,
    )
    summary = ingest(args.source, args.out, params, ctx.progress("ingest"))
    ctx.info(
        f"ingested {summary['conditions']} images into {summary['store']} "
        f"({summary['seconds']:.1f} s, {summary['images_per_s']} images/s)"
    )
    return summary
