"""The ranking methods, registered once: name -> :class:`~hdt_pipeline.registry.MethodSpec`.

Each method's ``run`` (imported on first use, from :mod:`.ranking`) takes a
:class:`~.ranking.MethodInput` and returns a :class:`~.ranking.Ranking`. Capabilities:
``"texels"`` the method needs every condition's texels in memory, ``"refine"``
the stage refines its kept set (uniform is the baseline that looks at no texel).
"""

from __future__ import annotations

from ..registry import MethodSpec, Registry

TEXELS, REFINE = "texels", "refine"

ANALYSIS_METHODS = Registry(
    "analysis method",
    MethodSpec(
        "adaptive",
        "hdt_pipeline.analysis.ranking:rank_adaptive",
        "the paper's ranking: each condition's error from all its neighbours",
        frozenset({REFINE}),
    ),
    MethodSpec(
        "greedy",
        "hdt_pipeline.analysis.ranking:rank_greedy",
        "drop the best-reproduced remaining condition, repeatedly",
        frozenset({TEXELS, REFINE}),
    ),
    MethodSpec(
        "uniform",
        "hdt_pipeline.analysis.ranking:rank_uniform",
        "evenly spread baseline (looks at no texel)",
    ),
)
