"""``hdt analyze STORE [--keep N | --max-error E] [--method M] [--refine S] [--features K] ...``.

Ranks the store's conditions by importance, keeps a subset and writes the
features synthesis matches on, into ``STORE/analysis`` (see
:mod:`hdt_pipeline.analysis.analyze`), with the picture ``analysis/importance.png``.
The options are the fields of :class:`~hdt_pipeline.analysis.AnalysisParams`,
and ``--scheduler`` (:class:`~hdt_pipeline.compute.ComputeParams`: where the ranking pass runs).
"""

from __future__ import annotations

import argparse

from .context import Context
from .options import add_options, build


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..analysis.params import AnalysisParams
    from ..compute.params import ComputeParams

    p.add_argument("store", help="the .hdt store to analyse")
    add_options(p, AnalysisParams, exclusive=(("keep", "max_error"),))
    add_options(p, ComputeParams)


def run(args: argparse.Namespace, ctx: Context) -> dict:
    from ..analysis import AnalysisParams, analyze
    from ..compute import ComputeParams, session

    params = build(AnalysisParams, args)
    with session(build(ComputeParams, args)):
        summary = analyze(args.store, params, ctx.progress("analyze"))
    ctx.info(
        f"kept {summary['kept']} of {summary['conditions']} conditions ({summary['method']}); "
        f"features explain {100 * summary['explained_ratio']:.2f}% of the variance; "
        f"picture {summary['picture']}"
    )
    return summary
