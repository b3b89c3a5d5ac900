"""The synthesis methods, registered once: name -> :class:`~hdt_pipeline.registry.MethodSpec`.

Each method's ``run`` (imported on first use) takes
``(features (H, W, K) float32, params, progress)`` and returns the source map
``(params.height, params.width, 2)`` int32 of (row, col) into the exemplar and the
parameters as run (the automatic choices filled in, e.g. the ``reuse`` of
:mod:`.remedy`); :func:`~.synthesize.run_method` dispatches on ``params.method``. Capability
``"patches"``: the method places patches (it uses ``patch`` and ``overlap``, and a
tileable tile must hold ``patch + overlap``).
"""

from __future__ import annotations

from ..registry import MethodSpec, Registry

PATCHES = "patches"

SYNTHESIS_METHODS = Registry(
    "synthesis method",
    MethodSpec(
        "pixel",
        "hdt_pipeline.synthesis.pixel:pixel",
        "texel by texel: k-coherence search over a pyramid (Ashikhmin runs)",
    ),
    MethodSpec(
        "quilt",
        "hdt_pipeline.synthesis.quilt:quilt",
        "image quilting: patches joined along minimum-error cuts (Efros-Freeman)",
        frozenset({PATCHES}),
    ),
    MethodSpec(
        "hybrid",
        "hdt_pipeline.synthesis.hybrid:hybrid",
        "quilting, then the overlap texels above the threshold re-synthesized by pixel",
        frozenset({PATCHES}),
    ),
    MethodSpec(
        "optimize",
        "hdt_pipeline.synthesis.optimize:optimize",
        "texture optimization: patch votes and nearest-patch search, self-tuning (Kaspar et al.)",
    ),
)
