"""The paper's per-vertex angles of a view or light direction, vectorized.

For a direction D from the surface towards the camera or a light, with the
vertex normal N and the wedge's tangent frame (T, sign):

- ``theta = angle(D, N)`` per vertex, in [0, pi/2]. D below the horizon
  (D . N < 0) is clamped to pi/2 and flagged.
- ``phi`` per wedge: the angle of the projection of D on the tangent plane,
  measured from T counter-clockwise about N, in [0, 2 pi). This is the local
  frame of :mod:`hdt_pipeline.grids` (x = T, y = sign * cross(N, T), z = N).
  The paper writes R = D x N, B = R x N; that B is minus the projection, so
  its angle differs from ours by pi: we use the projection itself, so that
  a direction at phi on the capture grid is the same direction here.
- D parallel (or antiparallel) to N, or of zero length: phi = 0.

phi is per wedge, not per vertex: the u direction differs between the charts
meeting at a UV seam, so each chart's corners get their own phi.
"""

from __future__ import annotations

import numpy as np

from ..asset import DirectionAngles
from . import _kernels


def surface_angles(
    normals: np.ndarray,
    tangents: np.ndarray,
    signs: np.ndarray,
    wedge_vertex: np.ndarray,
    dirs: np.ndarray,
) -> DirectionAngles:
    """theta per vertex and phi per wedge of per-vertex directions ``dirs`` (V, 3).

    Parameters
    ----------
    normals : (V, 3) float unit vertex normals
    tangents : (W, 3) float unit; signs : (W,) float; wedge_vertex : (W,) int
    dirs : (V, 3) float, need not be unit (zero length: theta = phi = 0)
    """
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    dirs = np.ascontiguousarray(dirs, dtype=np.float64)
    theta, below = _kernels.vertex_theta(normals, dirs)
    phi = _kernels.wedge_phi(
        np.ascontiguousarray(wedge_vertex, dtype=np.int64),
        normals,
        np.ascontiguousarray(tangents, dtype=np.float64),
        np.ascontiguousarray(signs, dtype=np.float64),
        dirs,
    )
    return DirectionAngles(theta=theta, phi=phi, below=below)
