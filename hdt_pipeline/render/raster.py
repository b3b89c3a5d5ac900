"""Rasterize a scene's triangles for its camera: which triangle each pixel sees.

The output is a visibility buffer (:class:`Frame`): per pixel the triangle
index and its perspective-correct barycentric coordinates. Any per-corner
attribute ``(T, 3, ...)`` is then interpolated at the visible pixels with
:func:`interpolate`. The kernels live in :mod:`._raster`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import _raster
from .scene import Camera


@dataclasses.dataclass(frozen=True)
class Frame:
    """Visibility of one image.

    Attributes
    ----------
    face : (H, W) int32 triangle index per pixel, -1 = background
    bary : (H, W, 3) float64 perspective-correct barycentrics of the triangle
    depth : (H, W) float64 distance along the view axis, inf = background
    """

    face: np.ndarray
    bary: np.ndarray
    depth: np.ndarray

    @property
    def covered(self) -> np.ndarray:
        """(H, W) bool: pixels that see a triangle."""
        return self.face >= 0


def focal_scales(camera: Camera, width: int, height: int) -> tuple[float, float]:
    """``(fx, fy)`` with ``x_ndc = fx * x / w``: vertical fov fixed, square pixels."""
    fy = 1.0 / np.tan(0.5 * camera.vfov)
    return fy * height / width, fy


def rasterize(points: np.ndarray, camera: Camera, width: int, height: int, cull: int) -> Frame:
    """Z-buffered rasterization.

    Parameters
    ----------
    points : (T, 3, 3) float world positions of the triangle corners
    camera : the camera
    width, height : image size in pixels
    cull : +1 / -1 cull back faces for right- / left-handed winding, 0 none
    """
    to_cam = camera.to_camera
    cam = np.ascontiguousarray(points @ to_cam[:3, :3].T + to_cam[:3, 3], dtype=np.float64)
    fx, fy = focal_scales(camera, width, height)
    screen, bary, count = _raster.setup_triangles(
        cam, width, height, fx, fy, camera.near, int(cull)
    )
    face, out_bary, inv_w = _raster.rasterize(screen, bary, count, width, height, camera.far)
    with np.errstate(divide="ignore"):
        depth = np.where(face >= 0, 1.0 / inv_w, np.inf)
    return Frame(face=face, bary=out_bary, depth=depth)


def interpolate(corner: np.ndarray, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Per-corner attribute (T, 3, ...) at pixels with triangle ``face`` (m,) and ``bary`` (m, 3).

    Returns (m, ...) float64.
    """
    flat = np.ascontiguousarray(corner, dtype=np.float64).reshape(corner.shape[0], 3, -1)
    out = _raster.interpolate_corners(
        flat, np.ascontiguousarray(face), np.ascontiguousarray(bary, dtype=np.float64)
    )
    return out.reshape(face.shape[0], *corner.shape[2:])
