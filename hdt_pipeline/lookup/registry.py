"""The condition lookups, registered once: name -> :class:`~hdt_pipeline.registry.MethodSpec`.

Each method's ``run(grid)`` (imported on first use, from :mod:`.conditions`)
builds the lookup over a :class:`~hdt_pipeline.grids.Grid` (``cubic`` from
:mod:`.rings`); see
:mod:`.conditions` and :mod:`.rings` (``cubic``) for what the methods compute.
"""

from __future__ import annotations

from ..registry import MethodSpec, Registry

#: ``idw``: this many nearest conditions, weighted by distance to the power -IDW_POWER.
IDW_K = 4
IDW_POWER = 4.0

INTERPOLATIONS = Registry(
    "interpolation",
    MethodSpec(
        "nearest",
        "hdt_pipeline.lookup.conditions:nearest",
        "the nearest stored condition (view and light chord distances)",
    ),
    MethodSpec(
        "idw",
        "hdt_pipeline.lookup.conditions:idw",
        f"the {IDW_K} nearest conditions weighted by distance^-{IDW_POWER:g}",
    ),
    MethodSpec(
        "barycentric",
        "hdt_pipeline.lookup.conditions:Barycentric.build",
        "3 view x 3 light taps of Delaunay triangles (needs every view-light pair)",
    ),
    MethodSpec(
        "cubic",
        "hdt_pipeline.lookup.rings:Cubic.build",
        "4x4 light Catmull-Rom taps over theta rings and phi, each with 4x4 view taps at "
        "the view's azimuth relative to it (ring grids only)",
    ),
    MethodSpec(
        "cubic-absolute",
        "hdt_pipeline.lookup.rings:CubicAbsolute.build",
        "4x4 view x 4x4 light Catmull-Rom taps over theta rings and absolute phi (ring grids only)",
    ),
)
