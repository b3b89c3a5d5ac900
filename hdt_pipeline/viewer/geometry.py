"""The shapes the viewer draws: a sphere, a plane and an asset's mesh, as per-corner arrays.

Each shape is a dict of float32 arrays over its triangles' corners (T * 3 rows):
``position`` (., 3), ``normal`` (., 3), ``tangent`` (., 3) along +s, ``sign``
(.,) of the bitangent (``sign * cross(N, T)`` along +t) and ``st`` (., 2) in
tile units, the attributes ``hdt render --angles pixel`` interpolates.
"""

from __future__ import annotations

import numpy as np

from ..asset import Scene

#: tiles across the sphere (around, pole to pole) and the plane
SPHERE_TILES = (4.0, 2.0)
PLANE_TILES = 2.0


def _grid_triangles(n_u: int, n_v: int) -> np.ndarray:
    """(2 * n_u * n_v, 3) int64 corner indices of a (n_v + 1) x (n_u + 1) vertex grid."""
    i, j = np.meshgrid(np.arange(n_v), np.arange(n_u), indexing="ij")
    a = (i * (n_u + 1) + j).ravel()
    b, c, d = a + 1, a + n_u + 1, a + n_u + 2
    return np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)])


def _shape(tris: np.ndarray, pos, normal, tangent, st) -> dict[str, np.ndarray]:
    corners = tris.reshape(-1)
    return {
        "position": pos[corners].astype(np.float32),
        "normal": normal[corners].astype(np.float32),
        "tangent": tangent[corners].astype(np.float32),
        "sign": np.ones(corners.size, np.float32),
        "st": st[corners].astype(np.float32),
    }


def sphere(n_u: int = 96, n_v: int = 48) -> dict[str, np.ndarray]:
    """The unit sphere about the origin, +Y up, the tile wrapping around it."""
    a = np.linspace(0.0, np.pi, n_v + 1)[:, None]  # from +Y
    b = np.linspace(0.0, 2.0 * np.pi, n_u + 1)[None, :]
    pos = np.stack(np.broadcast_arrays(np.sin(a) * np.sin(b), np.cos(a), np.sin(a) * np.cos(b)), -1)
    tangent = np.stack(np.broadcast_arrays(np.cos(b), 0.0 * a, -np.sin(b)), -1)
    s, t = np.broadcast_arrays(b / (2 * np.pi) * SPHERE_TILES[0], (1 - a / np.pi) * SPHERE_TILES[1])
    st = np.stack([s, t], -1)
    flat = [x.reshape(-1, x.shape[-1]) for x in (pos, pos, tangent, st)]
    return _shape(_grid_triangles(n_u, n_v), *flat)


def plane() -> dict[str, np.ndarray]:
    """A 2 x 2 square in z = 0 facing +Z, +s along +X."""
    xy = np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]], np.float64)
    pos = np.concatenate([xy, np.zeros((4, 1))], 1)
    normal = np.tile([0.0, 0.0, 1.0], (4, 1))
    tangent = np.tile([1.0, 0.0, 0.0], (4, 1))
    st = (xy + 1.0) * 0.5 * PLANE_TILES
    return _shape(np.array([[0, 1, 2], [2, 1, 3]]), pos, normal, tangent, st)


def mesh(scene: Scene) -> dict[str, np.ndarray]:
    """An asset's triangles (requires normals and tangents, as the OSL package does)."""
    n = scene.n_triangles * 3
    return {
        "position": scene.points.reshape(n, 3).astype(np.float32),
        "normal": scene.normals.reshape(n, 3).astype(np.float32),
        "tangent": scene.tangents.reshape(n, 3).astype(np.float32),
        "sign": np.where(scene.signs.reshape(n) < 0.0, -1.0, 1.0).astype(np.float32),
        "st": scene.st.reshape(n, 2).astype(np.float32),
    }
