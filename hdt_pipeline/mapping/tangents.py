"""Vertex normals and per-wedge tangent frames from the UV gradients.

The tangent of a wedge (a vertex within one UV chart) is the area-weighted sum
of its faces' dP/ds, orthonormalised against the vertex normal; the sign
makes ``sign * cross(N, T)`` point along +t (mirrored charts get -1). Faces
whose UV triangle has no area add nothing; a wedge left with no usable s
direction takes its t direction turned by 90 degrees, or any perpendicular.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import _kernels


@dataclasses.dataclass(frozen=True)
class TangentFrames:
    """Per-wedge frames.

    Attributes
    ----------
    tangents : (W, 3) float64 unit, perpendicular to the wedge's vertex normal
    signs : (W,) float64 +1/-1 handedness
    degenerate_uv_faces : int, faces whose UV triangle has no area
    fallback_wedges : int, wedges whose tangent is not from an s gradient
    """

    tangents: np.ndarray
    signs: np.ndarray
    degenerate_uv_faces: int
    fallback_wedges: int


def vertex_normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, (V, 3) float64 ((0, 1, 0) for isolated vertices)."""
    return _kernels.vertex_normals(
        np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(faces, dtype=np.int64)
    )


def tangent_frames(
    points: np.ndarray,
    faces: np.ndarray,
    normals: np.ndarray,
    st: np.ndarray,
    wedge_vertex: np.ndarray,
    corner_wedge: np.ndarray,
) -> TangentFrames:
    """Tangent and handedness of every wedge.

    Parameters
    ----------
    points : (V, 3) float; faces : (F, 3) int; normals : (V, 3) float unit
    st : (W, 2) float, wedge texture coordinates
    wedge_vertex : (W,) int; corner_wedge : (F * 3,) int
    """
    t_acc, b_acc, degenerate = _kernels.accumulate_uv_gradients(
        np.ascontiguousarray(points, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64),
        np.ascontiguousarray(corner_wedge, dtype=np.int64),
        np.ascontiguousarray(st, dtype=np.float64),
        int(st.shape[0]),
    )
    wedge_normal = np.ascontiguousarray(np.asarray(normals, dtype=np.float64)[wedge_vertex])
    tangents, signs, fallback = _kernels.orthonormal_tangents(t_acc, b_acc, wedge_normal)
    return TangentFrames(tangents, signs, int(degenerate), int(fallback))
