"""The one rasterizer: which triangle each pixel centre sees, for the renderer's camera
(:func:`rasterize`, or :func:`project` once and then any band of rows of any
sub-pixel frame) and for the bake's UV layout (:func:`rasterize_uv`).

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


#: The kernels a camera render calls (:func:`project`, :meth:`ScreenTriangles.band`,
#: :func:`interpolate`), for :func:`~hdt_pipeline.jit.load_cached`.
RENDER_KERNELS = (_kernels.setup_triangles, _kernels.rasterize, _kernels.interpolate_corners)


def focal_scales(camera: Camera, width: int, height: int) -> tuple[float, float]:
    """``(fx, fy)`` with ``x_ndc = fx * x / w``: vertical fov fixed, square pixels."""
    fy = 1.0 / np.tan(0.5 * camera.vfov)
    return fy * height / width, fy


@dataclasses.dataclass(frozen=True)
class ScreenTriangles:
    """Triangles projected, culled and clipped for one camera and image size
    (:func:`project`), before any sample offset: any band of rows of any sub-pixel
    frame is drawn from them (:meth:`band`).

    Attributes
    ----------
    screen : (T, 2, 3, 3) float64 per sub-triangle and vertex ``(x, y, w)`` in pixels, unsnapped
    bary : (T, 2, 3, 3) float64 per sub-vertex its barycentrics in the triangle
    count : (T,) int64 sub-triangles (0 = culled or clipped away)
    width, height : image size in pixels
    far : far clipping distance
    """

    screen: np.ndarray
    bary: np.ndarray
    count: np.ndarray
    width: int
    height: int
    far: float

    def band(
        self, offsets: np.ndarray, row0: int, row1: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows [row0, row1) of the frames sampled at ``offsets`` (N, 2) ``(dx, dy)``
        (|.| < 1 pixel, x right, y down, from the pixel centres).

        Returns face (N, R, W) int32 (-1 = background), bary (N, R, W, 3) float64 and
        inv_w (N, R, W) float64 (0 = background), R = row1 - row0: those rows of the
        whole frames, bit for bit.
        """
        return _kernels.rasterize(
            self.screen,
            self.bary,
            self.count,
            np.ascontiguousarray(np.reshape(offsets, (-1, 2)), dtype=np.float64),
            int(row0),
            int(row1),
            self.width,
            float(self.far),
        )

    def frame(self, offset: tuple[float, float] = (0.0, 0.0)) -> Frame:
        """The whole frame sampled at ``offset``."""
        face, bary, inv_w = self.band(np.array([offset]), 0, self.height)
        return _frame(face[0], bary[0], inv_w[0])


def project(
    points: np.ndarray, camera: Camera, width: int, height: int, cull: int
) -> ScreenTriangles:
    """The triangles as the camera sees them, set up for :meth:`ScreenTriangles.band`.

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
    screen, bary, count = _kernels.setup_triangles(
        cam, width, height, fx, fy, camera.near, int(cull)
    )
    return ScreenTriangles(screen, bary, count, width, height, camera.far)


def rasterize(
    points: np.ndarray,
    camera: Camera,
    width: int,
    height: int,
    cull: int,
    offset: tuple[float, float] = (0.0, 0.0),
) -> Frame:
    """Z-buffered rasterization of one frame (:func:`project`, then the whole frame).

    ``offset`` : (dx, dy) where in each pixel to sample, from its centre, in pixels
    (x right, y down); the supersampling's sub-pixel positions. Other parameters as
    :func:`project`.
    """
    return project(points, camera, width, height, cull).frame(offset)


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
    # snapped here as before; the kernel's snap of a snapped corner is the identity
    screen[:, 0, :, :2] = np.round(np.asarray(corner_xy) * _kernels.SUBPIXEL) / _kernels.SUBPIXEL
    bary = np.zeros((n, 2, 3, 3))
    bary[:, 0] = np.eye(3)
    count = np.ones(n, np.int64)
    return ScreenTriangles(screen, bary, count, width, height, np.inf).frame()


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
