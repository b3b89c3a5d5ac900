"""The one rasterizer (:mod:`.frame`, kernels in :mod:`._kernels`), used by the
renderer (camera view) and the bake (UV layout)."""

from .. import lazy

#: public name -> the submodule defining it (imported on first use: :mod:`hdt_pipeline.lazy`)
_EXPORTS = {
    "Frame": "frame",
    "RENDER_KERNELS": "frame",
    "ScreenTriangles": "frame",
    "focal_scales": "frame",
    "interpolate": "frame",
    "project": "frame",
    "rasterize": "frame",
    "rasterize_uv": "frame",
}
__all__ = sorted(_EXPORTS)
lazy.exports(__name__, _EXPORTS)
