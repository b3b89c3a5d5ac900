"""The triangulation of a set of directions on the polar plane, decided by a rule.

A Delaunay triangulation is unique only where no four points are co-circular.
On ring grids every quad between two theta rings is an isosceles trapezoid,
hence exactly co-circular, and which diagonal Qhull picks is decided by
rounding (a one-ulp change of one phi flips a third of the triangles). Here
the choice is a rule, the same for every grid:

*Co-circular tie rule.* Every direction gets a rank: its order by rounded
(theta, phi) in degrees (``grids.ANGLE_DECIMALS_DEG``; theta first, then phi,
so the rank does not move with the last bits of an angle). An interior edge
whose two triangles form a quad with ``|incircle| <= COCIRCULAR_TOL`` (the
determinant in units of the quad's squared size, squared) is a tie; of the
two diagonals of a tie the one whose lower endpoint rank is smaller wins.
Edges are flipped until every tie holds its winner; each flip lowers the sum
over edges of their lower endpoint rank, so the loop ends. On a ring grid
every trapezoid gets the diagonal from its inner lower-phi corner to its
outer higher-phi corner.

Quads that are not ties keep Qhull's (unique) Delaunay diagonal.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ParameterError
from ..grids import ANGLE_DECIMALS_DEG, polar_plane
from . import _kernels

#: |incircle| below this (relative to the spread of the points, to the 4th) is a tie.
COCIRCULAR_TOL = 1e-9


def _ranks(dirs: np.ndarray) -> np.ndarray:
    """(n,) int64 rank of each direction by rounded (theta, phi) degrees."""
    deg = np.round(np.degrees(np.asarray(dirs, dtype=np.float64)), ANGLE_DECIMALS_DEG)
    order = np.lexsort((deg[:, 1], deg[:, 0]))
    rank = np.empty(order.size, np.int64)
    rank[order] = np.arange(order.size)
    return rank


def _incircle(a, b, c, d) -> float:
    """> 0 when ``d`` lies inside the circle through ``a, b, c`` (counter-clockwise),
    in units of the quad's size to the 4th (so the tie test does not depend on scale)."""
    m = np.array(
        [[p[0] - d[0], p[1] - d[1], (p[0] - d[0]) ** 2 + (p[1] - d[1]) ** 2] for p in (a, b, c)]
    )
    size = m[:, 2].max()
    return float(np.linalg.det(m)) / (size * size)


def _ccw(xy: np.ndarray, tri: tuple[int, int, int]) -> tuple[int, int, int]:
    a, b, c = tri
    cross = (xy[b, 0] - xy[a, 0]) * (xy[c, 1] - xy[a, 1]) - (xy[b, 1] - xy[a, 1]) * (
        xy[c, 0] - xy[a, 0]
    )
    return (a, b, c) if cross > 0 else (a, c, b)


def _edge_map(simplices: list[tuple[int, int, int]]) -> dict[tuple[int, int], list[int]]:
    edges: dict[tuple[int, int], list[int]] = {}
    for s, tri in enumerate(simplices):
        for k in range(3):
            e = tuple(sorted((tri[k], tri[(k + 1) % 3])))
            edges.setdefault(e, []).append(s)
    return edges


def settle_ties(xy: np.ndarray, simplices: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """Apply the co-circular tie rule to a Delaunay triangulation.

    Parameters
    ----------
    xy : (n, 2) float64 points; simplices : (s, 3) int triangles; rank : (n,) int64

    Returns
    -------
    (s, 3) int32 triangles, counter-clockwise, sorted (deterministic order).
    """
    tris = [_ccw(xy, tuple(int(v) for v in t)) for t in simplices]
    changed = True
    while changed:
        changed = False
        for (a, c), owners in sorted(_edge_map(tris).items()):
            if len(owners) != 2:
                continue
            s, t = owners
            b = next(v for v in tris[s] if v not in (a, c))
            d = next(v for v in tris[t] if v not in (a, c))
            if min(rank[b], rank[d]) >= min(rank[a], rank[c]):
                continue
            p, q, r = tris[s]
            if abs(_incircle(xy[p], xy[q], xy[r], xy[d])) > COCIRCULAR_TOL:
                continue
            tris[s] = _ccw(xy, (b, d, a))
            tris[t] = _ccw(xy, (b, d, c))
            changed = True
            break  # the edge map is stale: rebuild it
    canon = sorted(tuple(np.roll(t, -int(np.argmin(t)))) for t in tris)
    return np.asarray(canon, dtype=np.int32).reshape(-1, 3)


def _neighbors(simplices: np.ndarray) -> np.ndarray:
    """(s, 3) int32: the simplex across the edge opposite each vertex, -1 on the hull."""
    out = np.full(simplices.shape, -1, np.int32)
    owner: dict[tuple[int, int], tuple[int, int]] = {}
    for s, tri in enumerate(simplices.tolist()):
        for j in range(3):
            e = tuple(sorted((tri[(j + 1) % 3], tri[(j + 2) % 3])))
            if e in owner:
                t, k = owner[e]
                out[s, j], out[t, k] = t, s
            else:
                owner[e] = (s, j)
    return out


def _hull_edges(neighbors: np.ndarray, simplices: np.ndarray) -> np.ndarray:
    s, j = np.nonzero(neighbors < 0)
    tri = simplices[s]
    return np.stack([tri[np.arange(s.size), (j + 1) % 3], tri[np.arange(s.size), (j + 2) % 3]], 1)


def _barycentric_transform(xy: np.ndarray, simplices: np.ndarray) -> np.ndarray:
    """(s, 3, 2) affine maps to barycentrics, laid out as ``scipy.spatial.Delaunay.transform``.

    Rows 0-1: the inverse of ``[v0 - v2, v1 - v2]``; row 2: ``v2``. Closed-form 2 x 2
    inverses (scipy's property goes through LAPACK, slow on a first call).
    """
    v = xy[simplices]  # (s, 3, 2)
    a = v[:, 0] - v[:, 2]
    b = v[:, 1] - v[:, 2]
    det = a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
    out = np.empty((simplices.shape[0], 3, 2))
    out[:, 0, 0] = b[:, 1] / det
    out[:, 0, 1] = -b[:, 0] / det
    out[:, 1, 0] = -a[:, 1] / det
    out[:, 1, 1] = a[:, 0] / det
    out[:, 2] = v[:, 2]
    return out


@dataclasses.dataclass(frozen=True)
class DirectionTriangulation:
    """Triangulation of a set of directions on the polar plane (Delaunay + the tie rule).

    ``single`` marks a set of one direction (every query gets it with weight 1).
    """

    vertices: np.ndarray  # (n, 2) polar-plane positions
    simplices: np.ndarray  # (s, 3) int32
    transform: np.ndarray  # (s, 3, 2) float64
    neighbors: np.ndarray  # (s, 3) int32
    hull_edges: np.ndarray  # (e, 2) int32
    single: bool

    @classmethod
    def build(cls, dirs: np.ndarray, what: str) -> DirectionTriangulation:
        """Over ``dirs`` (n, 2) theta, phi radians; ``what`` names them in errors."""
        from scipy.spatial import Delaunay, QhullError  # here: only barycentric builds one

        xy = np.ascontiguousarray(polar_plane(dirs[:, 0], dirs[:, 1]))
        if xy.shape[0] == 1:
            z = np.zeros((0, 3), np.int32)
            return cls(xy, z, np.zeros((0, 3, 2)), z, np.zeros((0, 2), np.int32), True)
        try:
            tri = Delaunay(xy)
        except (QhullError, ValueError):
            raise ParameterError(
                "interp",
                f"barycentric needs the {what} directions to span an area "
                f"(got {xy.shape[0]} collinear or too few); use idw or nearest",
            ) from None
        simplices = settle_ties(xy, tri.simplices, _ranks(dirs))
        neighbors = _neighbors(simplices)
        return cls(
            vertices=xy,
            simplices=simplices,
            transform=_barycentric_transform(xy, simplices),
            neighbors=neighbors,
            hull_edges=np.ascontiguousarray(_hull_edges(neighbors, simplices), dtype=np.int32),
            single=False,
        )

    def locate(self, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vertex taps (m, 3) int64 and weights (m, 3) float64 of unit vectors (m, 3)."""
        m = vectors.shape[0]
        if self.single:
            w = np.zeros((m, 3))
            w[:, 0] = 1.0
            return np.zeros((m, 3), np.int64), w
        return _kernels.locate(
            np.ascontiguousarray(vectors, dtype=np.float64),
            self.vertices,
            self.simplices,
            self.transform,
            self.neighbors,
            self.hull_edges,
        )
