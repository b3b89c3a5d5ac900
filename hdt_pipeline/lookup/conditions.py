"""Condition lookup: which stored conditions a query (view, light) blends, and how much.

The one condition lookup of the toolkit: the renderer and the bake both call it.

A method is built once from the store's conditions and answers, for ``m``
queries and ``L`` lights, taps ``(m, L, K)`` (rows of the store's conditions)
with weights ``(m, L, K)`` that sum to 1; a query that falls on a stored
condition gets weight 1 there (within 1e-9 rad). Queries are unit vectors in
the local frame (``grids.to_vector`` of the angles), on or above the horizon.
Registry: :data:`~.registry.INTERPOLATIONS` (``nearest``, ``idw``, ``barycentric``);
a spec's ``run(grid)`` (:func:`nearest`, :func:`idw`, :meth:`Barycentric.build`)
builds the method over a :class:`~hdt_pipeline.grids.Grid`.

Condition distance (``nearest`` and ``idw``)
--------------------------------------------
A condition is the point ``(v, l)`` in R^6 stacking the unit vectors of its
view and light directions (local frame of :mod:`hdt_pipeline.grids`). The
distance of two conditions is the Euclidean distance there,
``sqrt(|v - v'|^2 + |l - l'|^2)``: each term is a chord, ``2 sin(a / 2)`` of the
great-circle angle ``a`` between the directions, so for small angles it is
``sqrt(a_view^2 + a_light^2)``. It is a true metric, azimuth-wrap free, and a
k-d tree answers exact k-nearest queries in it.

``idw``: the ``k = 4`` nearest conditions weighted by ``d^-p`` with ``p = 4``
(the rule of the public Mitsuba BTF plugin), normalised; a query closer than
``EXACT_DISTANCE`` to a condition takes it alone (no division by zero).

``barycentric``: the view directions and the light directions are each
triangulated (Delaunay on :func:`hdt_pipeline.grids.polar_plane`, where radius
is theta, so the azimuth wrap is no seam); a query direction gets the three
vertices of its triangle with barycentric weights (outside the grid's hull: the
nearest point of the hull boundary). The condition taps are the 3 x 3 product
of view and light taps, which requires the store to hold every (view, light)
pair of its directions. A single view (light-only store) counts as weight 1.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import Delaunay, QhullError, cKDTree

from ..errors import ParameterError
from ..grids import Grid, grid_from_conditions, polar_plane, to_vector
from . import _kernels
from .registry import IDW_K, IDW_POWER, INTERPOLATIONS

#: Distance below which a query is on a stored condition (radians-ish, chord units).
EXACT_DISTANCE = 1e-9


def _condition_vectors(dirs: np.ndarray) -> np.ndarray:
    """(..., 4) theta_v, phi_v, theta_l, phi_l -> (..., 6) stacked unit vectors."""
    return np.concatenate(
        [to_vector(dirs[..., 0], dirs[..., 1]), to_vector(dirs[..., 2], dirs[..., 3])], axis=-1
    )


def _queries(view: np.ndarray, light: np.ndarray) -> np.ndarray:
    """(m, 3) view and (m, L, 3) light unit vectors -> (m, L, 6) condition vectors."""
    m, n_lights = light.shape[:2]
    v = np.broadcast_to(view[:, None, :], (m, n_lights, 3))
    return np.concatenate([v, light], axis=-1)


@dataclasses.dataclass(frozen=True)
class KNearest:
    """``nearest`` (k = 1) and ``idw`` (k = 4, p = 4) in the condition distance."""

    tree: cKDTree
    k: int
    power: float

    @classmethod
    def build(cls, grid: Grid, k: int, power: float) -> KNearest:
        return cls(cKDTree(_condition_vectors(grid.conditions)), min(k, grid.n), power)

    def taps(self, view: np.ndarray, light: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Taps and weights (m, L, k) of view (m, 3) and light (m, L, 3) unit vectors."""
        q = _queries(view, light)
        shape = q.shape[:2]
        d, idx = self.tree.query(q.reshape(-1, 6), k=self.k)
        d = np.asarray(d, dtype=np.float64).reshape(-1, self.k)
        idx = np.asarray(idx, dtype=np.int64).reshape(-1, self.k)
        if self.k == 1:
            w = np.ones_like(d)
        else:
            inv = np.maximum(d, EXACT_DISTANCE) ** -self.power
            w = inv / inv.sum(axis=1, keepdims=True)
            exact = d[:, 0] < EXACT_DISTANCE
            w[exact] = 0.0
            w[exact, 0] = 1.0
        return idx.reshape(*shape, self.k), w.reshape(*shape, self.k)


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
    """Delaunay triangulation of a set of directions on the polar plane.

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
        xy = polar_plane(dirs[:, 0], dirs[:, 1])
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
        return cls(
            vertices=np.ascontiguousarray(xy),
            simplices=tri.simplices.astype(np.int32),
            transform=_barycentric_transform(xy, tri.simplices),
            neighbors=tri.neighbors.astype(np.int32),
            hull_edges=tri.convex_hull.astype(np.int32),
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


@dataclasses.dataclass(frozen=True)
class Barycentric:
    """3 view taps x 3 light taps over triangulations of the view and light sets."""

    views: DirectionTriangulation
    lights: DirectionTriangulation
    condition_of: np.ndarray  # (n_views, n_lights) int64 condition row

    @classmethod
    def build(cls, grid: Grid) -> Barycentric:
        table = np.full((grid.views.shape[0], grid.lights.shape[0]), -1, np.int64)
        table[grid.view_index, grid.light_index] = np.arange(grid.n)
        if np.any(table < 0):
            raise ParameterError(
                "interp",
                f"barycentric needs every (view, light) pair of the store's directions; "
                f"it holds {grid.n} of {table.size}: use idw or nearest",
            )
        return cls(
            DirectionTriangulation.build(grid.views, "view"),
            DirectionTriangulation.build(grid.lights, "light"),
            table,
        )

    def taps(self, view: np.ndarray, light: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Taps and weights (m, L, 9) of view (m, 3) and light (m, L, 3) unit vectors."""
        m, n_lights = light.shape[:2]
        vi, vw = self.views.locate(view)
        li, lw = self.lights.locate(light.reshape(-1, 3))
        return _kernels.product_taps(
            vi, vw, li.reshape(m, n_lights, 3), lw.reshape(m, n_lights, 3), self.condition_of
        )


def nearest(grid: Grid) -> KNearest:
    """``nearest``: the one nearest stored condition."""
    return KNearest.build(grid, 1, 0.0)


def idw(grid: Grid) -> KNearest:
    """``idw``: the ``IDW_K`` nearest conditions weighted by ``d^-IDW_POWER``."""
    return KNearest.build(grid, IDW_K, IDW_POWER)


def build_interpolation(name: str, conditions: np.ndarray):
    """The interpolation method ``name`` over store conditions (n, 4) radians.

    Returns an object with ``taps(view (m, 3), light (m, L, 3)) -> (idx, w)`` (unit
    vectors in the local frame), both (m, L, K): int64 condition rows and float64
    weights summing to 1.
    """
    return INTERPOLATIONS.spec(name, "interp").run(grid_from_conditions(conditions))
