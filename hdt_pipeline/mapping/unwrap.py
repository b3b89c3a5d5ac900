"""UV unwrapping with xatlas, and the scale of texture coordinates on the surface.

xatlas keeps the face order of its input, so its per-corner coordinates are
written as a face-varying primvar of the welded mesh (no vertex split).
"""

from __future__ import annotations

import time

import numpy as np


def unwrap(points: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, dict]:
    """Charts and packed texture coordinates for a mesh without UVs.

    Parameters
    ----------
    points : (V, 3) float
    faces : (F, 3) int

    Returns
    -------
    corner_uv : (F * 3, 2) float64 in [0, 1] (the packed atlas), per face corner
    info : dict with ``charts`` (int) and ``seconds`` (float)
    """
    import xatlas

    t0 = time.perf_counter()
    atlas = xatlas.Atlas()
    atlas.add_mesh(
        np.ascontiguousarray(points, dtype=np.float32),
        np.ascontiguousarray(faces, dtype=np.uint32),
    )
    atlas.generate()
    _vmapping, indices, uvs = atlas[0]
    corner_uv = np.asarray(uvs, dtype=np.float64)[np.asarray(indices, dtype=np.int64).ravel()]
    info = {"charts": int(atlas.chart_count), "seconds": time.perf_counter() - t0}
    return corner_uv, info


def world_per_uv(points: np.ndarray, faces: np.ndarray, corner_uv: np.ndarray) -> float:
    """World units one unit of texture coordinate covers: sqrt(surface area / UV area).

    Returns 0.0 when the UV layout has no area (every UV triangle degenerate).
    """
    p = np.asarray(points, dtype=np.float64)[faces]
    world = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    uv = np.asarray(corner_uv, dtype=np.float64).reshape(-1, 3, 2)
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    uv_area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    return float(np.sqrt(world / uv_area)) if uv_area > 0 else 0.0


def weld_wedges(
    faces: np.ndarray, corner_uv: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group face corners into wedges: corners sharing a vertex and a texture coordinate.

    A wedge is what a face-varying indexed primvar indexes: the seam of a UV
    atlas gives one vertex several wedges, one per chart meeting there.

    Returns
    -------
    st : (W, 2) float64, texture coordinate of each wedge
    wedge_vertex : (W,) int64, the vertex of each wedge
    corner_wedge : (F * 3,) int64, the wedge of each face corner
    """
    corner_vertex = np.asarray(faces, dtype=np.int64).ravel()
    uv = np.asarray(corner_uv, dtype=np.float32).astype(np.float64)
    keys = np.column_stack([corner_vertex.astype(np.float64), uv])
    unique, corner_wedge = np.unique(keys, axis=0, return_inverse=True)
    return (
        unique[:, 1:].copy(),
        unique[:, 0].astype(np.int64),
        corner_wedge.ravel().astype(np.int64),
    )
