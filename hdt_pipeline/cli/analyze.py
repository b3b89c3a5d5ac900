"""``hdt analyze STORE [--keep N | --max-error E] [--method M] [--refine S] [--features K] ...``.

Ranks the store's conditions by importance, keeps a subset and writes the
features synthesis matches on, into ``STORE/analysis`` (see
:mod:`hdt_pipeline.analysis.analyze`), with the picture ``analysis/importance.png``.
"""

from __future__ import annotations

import argparse

from .context import Context

METHOD_NAMES = ("adaptive", "greedy", "uniform")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("store", help="the .hdt store to analyse")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument(
        "--keep",
        type=int,
        metavar="N",
        help="conditions to keep (default: half, at most 2048)",
    )
    budget.add_argument(
        "--max-error",
        type=float,
        metavar="E",
        help="keep the smallest set whose dropped conditions interpolate within E "
        "(mean absolute difference per texel and channel)",
    )
    p.add_argument(
        "--method",
        choices=METHOD_NAMES,
        default="adaptive",
        help="adaptive: the paper's ranking; greedy: drop the best-reproduced condition "
        "repeatedly; uniform: evenly spread baseline (default: adaptive)",
    )
    p.add_argument(
        "--refine",
        type=int,
        default=4,
        metavar="S",
        help="sweeps of exchanges that move kept conditions to where the dropped ones "
        "are reproduced worst (adaptive, greedy; 0: the ranking's top N as is; default: 4)",
    )
    p.add_argument(
        "--features",
        type=int,
        default=16,
        metavar="K",
        help="feature components per texel (default: 16)",
    )
    p.add_argument(
        "--resolution",
        type=int,
        metavar="R",
        help="rank on textures box-filtered to R texels high (default: full)",
    )
    p.add_argument(
        "--exact-sad",
        action="store_true",
        help="also compute the paper's exact pairwise texel SAD table (<= 64x64)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the randomized SVD (default: 0)")


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..analysis import AnalysisParams, analyze

    params = AnalysisParams(
        keep=args.keep,
        max_error=args.max_error,
        method=args.method,
        refine=args.refine,
        features=args.features,
        resolution=args.resolution,
        exact_sad=args.exact_sad,
        seed=args.seed,
    )
    summary = analyze(args.store, params, ctx.progress("analyze"))
    ctx.info(
        f"kept {summary['kept']} of {summary['conditions']} conditions ({summary['method']}); "
        f"features explain {100 * summary['explained_ratio']:.2f}% of the variance; "
        f"picture {summary['picture']}"
    )
    return summary
