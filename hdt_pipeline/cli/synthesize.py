"""``hdt synthesize STORE --size W[xH] --method pixel|quilt|hybrid ...``: a tile of any size.

Options left out take the defaults of
:class:`hdt_pipeline.synthesis.params.SynthesisParams` (one place for them).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .args import size
from .context import Context

#: (flag, SynthesisParams field, type, help)
TUNING = (
    ("--method", "method", str, "pixel, quilt or hybrid (default hybrid)"),
    ("--seed", "seed", int, "random seed (default 0)"),
    ("--patch", "patch", int, "patch side, quilt/hybrid (default 32)"),
    ("--overlap", "overlap", int, "patch overlap, below the patch (default 8)"),
    ("--tolerance", "tolerance", float, "quilt: candidates within (1 + t) of the best (0.1)"),
    ("--threshold", "threshold", float, "hybrid: overlap error to re-synthesize above (0.15)"),
    ("--k", "k", int, "k-coherence set size, pixel/hybrid (default 4)"),
    ("--levels", "levels", int, "pixel: pyramid levels (default 3)"),
    ("--passes", "passes", int, "correction passes, pixel/hybrid (default 2)"),
    ("--radius", "radius", int, "neighbourhood radius, pixel/hybrid (default 2)"),
    ("--coherence", "coherence", float, "pixel: cost of leaving a neighbour's run (0.2)"),
    ("--max-features", "max_features", int, "features kept for matching (default 16)"),
    ("--metric-conditions", "metric_conditions", int, "conditions the metrics use (32)"),
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("store", type=Path, help="the STORE.hdt (analysed: run `hdt analyze` first)")
    p.add_argument("--size", required=True, help="tile size, N or WxH texels (any value)")
    p.add_argument("--tileable", action="store_true", help="the tile wraps around seamlessly")
    p.add_argument("--name", help="group name synthesis/NAME (default: the method)")
    for flag, field, kind, text in TUNING:
        p.add_argument(flag, dest=field, type=kind, default=None, help=text)
    p.add_argument("--contact-sheet", type=Path, help="also write exemplar | tile as a PNG")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..store import open_store
    from ..synthesis import SynthesisParams, synthesize
    from ..tiles import source_map

    width, height = size("--size", args.size)
    given = {f: getattr(args, f) for _, f, _, _ in TUNING if getattr(args, f) is not None}
    params = SynthesisParams(width=width, height=height, tileable=args.tileable, **given)
    summary = synthesize(args.store, params, args.name, ctx.progress("synthesize"))
    m = summary["metrics"]
    ctx.info(
        f"synthesized {width}x{height} ({params.method}) into {summary['group']} in "
        f"{summary['timings']['synthesis_s']:.2f} s: patch coherence {m['patch_coherence']:.4f}, "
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
