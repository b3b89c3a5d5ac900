"""``hdt synthesize STORE --size W[xH] --method pixel|quilt|hybrid ...``: a tile of any size.

The options are the fields of :class:`hdt_pipeline.synthesis.params.SynthesisParams`
(options left out take its defaults); ``--size`` gives its width and height;
``--scheduler`` (:class:`~hdt_pipeline.compute.ComputeParams`) is where the
full metrics (``--metrics full``) run, a task per block of conditions
(:mod:`hdt_pipeline.synthesis.metrics_blocks`); synthesis itself and the
sampled metrics run in process.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .args import size
from .context import Context
from .options import add_options, build


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..compute.params import ComputeParams
    from ..synthesis.params import SynthesisParams

    p.add_argument("store", type=Path, help="the STORE.hdt (analysed: run `hdt analyze` first)")
    p.add_argument("--size", required=True, help="tile size, N or WxH texels (any value)")
    p.add_argument("--name", help="group name synthesis/NAME (default: the method)")
    add_options(p, SynthesisParams)
    add_options(p, ComputeParams)
    p.add_argument("--contact-sheet", type=Path, help="also write exemplar | tile as a PNG")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..compute import ComputeParams, session
    from ..store import open_store
    from ..synthesis import SynthesisParams, synthesize
    from ..tiles import source_map

    width, height = size("--size", args.size)
    params = build(SynthesisParams, args, width=width, height=height)
    compute = build(ComputeParams, args)  # checked either way; the sampled metrics stay here
    with session(compute if params.metrics == "full" else None):
        summary = synthesize(args.store, params, args.name, ctx.progress("synthesize"))
    m = summary["metrics"]
    ctx.info(
        f"synthesized {width}x{height} ({params.method}) into {summary['group']} in "
        f"{summary['timings']['synthesis_s']:.2f} s; {params.metrics} metrics "
        f"({summary['timings']['metrics_s']:.2f} s): patch coherence {m['patch_coherence']:.4f}, "
        f"seam error {m['seam_error']:.4f}, structure {m['structure']:.4f}"
    )
    if args.contact_sheet:
        from ..synthesis.sheet import synthesis_sheet

        store = open_store(args.store)
        title = f"{store.path.name}: {summary['group']} ({params.method}, seed {params.seed})"
        sheet = synthesis_sheet(
            store, source_map(store, summary["name"]), args.contact_sheet, title
        )
        summary["contact_sheet"] = str(sheet)
        ctx.info(f"wrote {sheet}")
    return summary
