"""Reference CPU shading of an hdt asset (``hdt render``).

:func:`render` reads the USD asset (:mod:`.scene`), rasterizes it
(:mod:`.raster`, kernels in :mod:`._raster`), looks the BTF up per pixel
(:mod:`.interpolation`, kernels in :mod:`._lookup`) and writes the frame
(:mod:`.output`); :mod:`.render` holds the orchestration and :mod:`.params`
its :class:`RenderParams`.
"""

from .params import RenderParams
from .render import render, render_scene

__all__ = ["RenderParams", "render", "render_scene"]
