"""Reference CPU shading of an hdt asset (``hdt render``).

:func:`render` reads the USD asset (:func:`hdt_pipeline.asset.read_asset`),
rasterizes it (:mod:`hdt_pipeline.raster`), looks the BTF up per pixel
(:mod:`hdt_pipeline.lookup`) and writes the frame (:mod:`.output`);
:mod:`.render` holds the orchestration and :mod:`.params` its :class:`RenderParams`.
"""

from .params import RenderParams
from .render import render, render_scene

__all__ = ["RenderParams", "render", "render_scene"]
