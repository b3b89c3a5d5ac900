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
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError
from ..grids import Grid, grid_from_conditions, to_vector
from . import _kernels
from .registry import IDW_K, IDW_POWER, INTERPOLATIONS
from .triangulation import DirectionTriangulation

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

#: Distance below which a query is on a stored condition (radians-ish, chord units).
EXACT_DISTANCE = 1e-9


@dataclasses.dataclass(frozen=True)
class Taps:
    """Condition taps in factored form (m queries, L lights).

    Condition ``table[a_idx, b_idx]`` gets weight ``a_w * b_w`` for every pair of an
    ``a`` tap and a ``b`` tap: for the product methods ``a`` are view directions and
    ``b`` light directions; a method whose taps are conditions has ``table`` (n, 1)
    and one ``b`` tap of weight 1.

    a_idx, a_w : (m, La, Ka) int64, float64 (La = 1: the same for every light, or L);
    b_idx, b_w : (m, L, Kb); table : (na, nb) int64
    """

    a_idx: np.ndarray
    a_w: np.ndarray
    b_idx: np.ndarray
    b_w: np.ndarray
    table: np.ndarray

    @classmethod
    def product(cls, vi, vw, li, lw, table: np.ndarray) -> Taps:
        """View taps (m, Kv) and light taps (m, L, Kl) of a view x light table."""
        return cls(
            np.ascontiguousarray(vi[:, None]),
            np.ascontiguousarray(vw[:, None]),
            np.ascontiguousarray(li),
            np.ascontiguousarray(lw),
            table,
        )

    @classmethod
    def flat(cls, idx: np.ndarray, w: np.ndarray, n: int) -> Taps:
        """Condition taps (m, L, K) as factored taps."""
        one = np.ones((*idx.shape[:2], 1))
        return cls(
            np.ascontiguousarray(idx, dtype=np.int64),
            np.ascontiguousarray(w, dtype=np.float64),
            np.zeros(one.shape, np.int64),
            one,
            np.arange(n, dtype=np.int64)[:, None],
        )

    def used_rows(self, scale: np.ndarray, held: np.ndarray) -> np.ndarray:
        """(n,) bool: the condition rows a lit light's taps read (scale (m, L, C), all 0 = off);
        rows ``held`` (n,) bool already may be left out (here they are marked as any)."""
        n = held.shape[0]
        return _kernels.used_rows(self.a_idx, self.a_w, self.b_idx, self.b_w, self.table, scale, n)

    def shade(self, st, start, row_of, scale, texels, smap) -> np.ndarray:
        """The lights' blend (m, C) float32 at samples ``st`` (m, 2), those of group ``g``
        (``start[g]:start[g + 1]``, (G + 1,) int64) with its taps (:func:`._kernels.shade`;
        ``row_of`` (n,) int64 the texel row of each condition read)."""
        parts = (self.a_idx, self.a_w, self.b_idx, self.b_w)
        if start.size - 1 != st.shape[0]:  # groups of several samples: their taps repeated
            group = np.repeat(np.arange(start.size - 1), np.diff(start))
            parts = tuple(np.ascontiguousarray(x[group]) for x in parts)
        return _kernels.shade(st, *parts, row_of[self.table], scale, texels, smap)

    def expand(self) -> tuple[np.ndarray, np.ndarray]:
        """Condition taps idx (m, L, Ka * Kb) int64 and weights (m, L, Ka * Kb), a-major."""
        idx = self.table[self.a_idx[..., :, None], self.b_idx[..., None, :]]
        w = self.a_w[..., :, None] * self.b_w[..., None, :]  # La = 1 broadcasts over lights
        shape = (*idx.shape[:2], -1)
        return idx.reshape(shape), w.reshape(shape)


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
        from scipy.spatial import cKDTree  # here: cubic renders need no scipy.spatial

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

    def factored(self, view: np.ndarray, light: np.ndarray) -> Taps:
        """The same taps as :class:`Taps` (the shading's form)."""
        return Taps.flat(*self.taps(view, light), self.tree.n)


def product_table(grid: Grid, what: str) -> np.ndarray:
    """(n_views, n_lights) int64 condition row of every (view, light) pair.

    Raises
    ------
    ParameterError : the grid misses a pair (method ``what`` needs them all).
    """
    table = np.full((grid.views.shape[0], grid.lights.shape[0]), -1, np.int64)
    table[grid.view_index, grid.light_index] = np.arange(grid.n)
    if np.any(table < 0):
        raise ParameterError(
            "interp",
            f"{what} needs every (view, light) pair of the store's directions; "
            f"it holds {grid.n} of {table.size}: use idw or nearest",
        )
    return table


class DirectionProduct:
    """View taps x light taps over two direction sets (the product interpolations).

    A subclass is a frozen dataclass with fields ``views``, ``lights`` (direction sets of
    type ``SET``, whose ``locate`` gives (m, K) int64 taps and float64 weights of (m, 3)
    unit vectors) and ``condition_of`` (n_views, n_lights) int64; ``NAME`` is its mode.
    """

    SET: type
    NAME: str

    @classmethod
    def from_grid(cls, grid: Grid):
        """The interpolation over a grid's view and light sets (each subclass's ``build``)."""
        return cls(
            cls.SET.build(grid.views, "view"),
            cls.SET.build(grid.lights, "light"),
            product_table(grid, cls.NAME),
        )

    def factored(self, view: np.ndarray, light: np.ndarray) -> Taps:
        """K view x K light taps of view (m, 3) and light (m, L, 3) unit vectors."""
        m, n_lights = light.shape[:2]
        vi, vw = self.views.locate(view)
        li, lw = self.lights.locate(light.reshape(-1, 3))
        shape = (m, n_lights, li.shape[-1])
        return Taps.product(vi, vw, li.reshape(shape), lw.reshape(shape), self.condition_of)

    def taps(self, view: np.ndarray, light: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Condition taps and weights (m, L, K*K) of view (m, 3) and light (m, L, 3)."""
        return self.factored(view, light).expand()


@dataclasses.dataclass(frozen=True)
class Barycentric(DirectionProduct):
    """3 view taps x 3 light taps over triangulations of the view and light sets."""

    SET = DirectionTriangulation
    NAME = "barycentric"

    views: DirectionTriangulation
    lights: DirectionTriangulation
    condition_of: np.ndarray  # (n_views, n_lights) int64 condition row

    @classmethod
    def build(cls, grid: Grid) -> Barycentric:
        return cls.from_grid(grid)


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
    weights summing to 1, and ``factored(view, light) -> Taps``, the same taps in
    the factored form the shading reads (``cubic``'s 256 taps a light only so).
    """
    return INTERPOLATIONS.spec(name, "interp").run(grid_from_conditions(conditions))
