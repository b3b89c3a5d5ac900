"""The one rasterizer: which triangle each pixel centre sees, for the renderer's camera
(:func:`rasterize`) and for the bake's UV layout (:func:`rasterize_uv`).

The output is a visibility buffer (:class:`Frame`): per pixel the triangle
index and its perspective-correct barycentric coordinates. Any per-corner
attribute ``(T, 3, ...)`` is then interpolated at the covered pixels with
:func:`interpolate`. Both views go through the same kernels (:mod:`._kernels`):
vertices snapped to 1/256 pixel, a pixel centre on an edge belongs to the
triangle, and of several triangles at a pixel the nearest wins, the lower
triangle index on an exact depth tie.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..asset import Camera
from . import _kernels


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


def rasterize(
    points: np.ndarray,
    camera: Camera,
    width: int,
    height: int,
    cull: int,
    offset: tuple[float, float] = (0.0, 0.0),
) -> Frame:
    """Z-buffered rasterization.

    Parameters
    ----------
    points : (T, 3, 3) float world positions of the triangle corners
    camera : the camera
    width, height : image size in pixels
    cull : +1 / -1 cull back faces for right- / left-handed winding, 0 none
    offset : (dx, dy) where in each pixel to sample, from its centre, in pixels
        (x right, y down); the supersampling's sub-pixel positions
    """
    to_cam = camera.to_camera
    cam = np.ascontiguousarray(points @ to_cam[:3, :3].T + to_cam[:3, 3], dtype=np.float64)
    fx, fy = focal_scales(camera, width, height)
    screen, bary, count = _kernels.setup_triangles(
        cam, width, height, fx, fy, camera.near, int(cull), float(offset[0]), float(offset[1])
    )
    return _frame(*_kernels.rasterize(screen, bary, count, width, height, camera.far))


def rasterize_uv(corner_xy: np.ndarray, width: int, height: int) -> Frame:
    """Rasterization of a flat layout (the bake's UV triangles), every triangle at depth 1.

    Parameters
    ----------
    corner_xy : (T, 3, 2) float corners in pixel units (x right, y down; pixel
        (r, c) has its centre at (c + 0.5, r + 0.5))
    width, height : image size in pixels

    Both windings are drawn (mirrored charts); barycentrics are affine. Where
    triangles overlap (an overlapping UV layout), the lower triangle index wins.
    """
    n = corner_xy.shape[0]
    screen = np.ones((n, 2, 3, 3))
    screen[:, 0, :, :2] = np.round(np.asarray(corner_xy) * _kernels.SUBPIXEL) / _kernels.SUBPIXEL
    bary = np.zeros((n, 2, 3, 3))
    bary[:, 0] = np.eye(3)
    count = np.ones(n, np.int64)
    return _frame(*_kernels.rasterize(screen, bary, count, width, height, np.inf))


def _frame(face: np.ndarray, bary: np.ndarray, inv_w: np.ndarray) -> Frame:
    with np.errstate(divide="ignore"):
        depth = np.where(face >= 0, 1.0 / inv_w, np.inf)
    return Frame(face=face, bary=bary, depth=depth)


def interpolate(corner: np.ndarray, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Per-corner attribute (T, 3, ...) at pixels with triangle ``face`` (m,) and ``bary`` (m, 3).

    Returns (m, ...) float64. ``face`` is passed on as int32 (:attr:`Frame.face`'s dtype)
    whatever its integer dtype, so that the kernel is compiled once.
    """
    flat = np.ascontiguousarray(corner, dtype=np.float64).reshape(corner.shape[0], 3, -1)
    out = _kernels.interpolate_corners(
        flat,
        np.ascontiguousarray(face, dtype=np.int32),
        np.ascontiguousarray(bary, dtype=np.float64),
    )
    return out.reshape(face.shape[0], *corner.shape[2:])
