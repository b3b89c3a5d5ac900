"""The one rasterizer (:mod:`.frame`, kernels in :mod:`._kernels`), used by the
renderer (camera view) and the bake (UV layout)."""

from .frame import Frame, focal_scales, interpolate, rasterize, rasterize_uv

__all__ = ["Frame", "focal_scales", "interpolate", "rasterize", "rasterize_uv"]
