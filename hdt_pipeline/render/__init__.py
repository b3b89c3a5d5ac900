"""Reference CPU shading of an hdt asset (``hdt render``).

:func:`render` reads the USD asset (:func:`hdt_pipeline.asset.read_asset`),
rasterizes it (:mod:`hdt_pipeline.raster`), looks the BTF up per pixel
(:mod:`hdt_pipeline.lookup`) and writes the frame (:mod:`.output`);
:mod:`.render` holds the orchestration and :mod:`.params` its :class:`RenderParams`.
"""

from .. import lazy

#: public name -> the submodule defining it (imported on first use: :mod:`hdt_pipeline.lazy`)
_EXPORTS = {
    "RenderParams": "params",
    "render": "render",
    "render_scene": "render",
    "render_sequence": "sequence",
}
__all__ = sorted(_EXPORTS)
lazy.exports(__name__, _EXPORTS)
