"""``cubic`` and ``cubic-absolute``: separable Catmull-Rom interpolation over
directions that lie on theta rings.

A set of directions is a *ring set* when, grouped by theta (rounded degrees,
``grids.ANGLE_DECIMALS_DEG``), every ring but the pole holds at least
``MIN_RING`` directions: paper127, ubo81, ubo151, coarse and medium are, with
rings of different phi counts. A query direction ``(theta, phi)`` gets:

- in theta, the non-uniform Catmull-Rom weights of the four rings around it
  (:func:`._kernels.catmull_rom`). Across the pole the ring at ``theta_1``
  continues as a mirrored ring at ``-theta_1`` (its phis turned by pi), so the
  interval ``[0, theta_1]`` has a ring below it; at the outermost interval the
  tangent is one-sided; beyond the outermost ring (or below the innermost, for a
  set without the pole) the ring itself, weight 1;
- on each of those rings, the periodic non-uniform Catmull-Rom weights in phi of
  the four samples around the query's phi (the pole: its one direction).

That is 4 x 4 = 16 direction taps, each with its *turn*: the query's azimuth on
the tap's ring minus the tap's own (0 for the pole).

``cubic-absolute``: a condition's taps are the product of its view taps and its
light taps (256). Each is interpolated at its own absolute azimuth, so between two
light taps the specular peak (at the mirror direction, which turns with the light)
sits at different view azimuths: on a ring grid with 30 deg steps, about the
lobe's half width, the light blend smears it.

``cubic`` (the relative-azimuth rule): for each light tap ``j`` the view taps are
taken at the view's azimuth turned by ``-TURN_FRACTION * turn_j``, so the relative
azimuth the peak depends on moves only ``(1 - TURN_FRACTION) * turn_j`` across the
light blend; the part of the texture that depends on the view's own azimuth moves
``TURN_FRACTION * turn_j``. Half way (0.5) keeps the gain at the peak of the
glossy lacquer and costs nothing on the towel, whose relief makes its images
depend on the view's own azimuth (fully relative, 1, costs it 36 %): see
``docs/interpolation.md``. A query on a sample still gets that sample alone (its
turn is 0). The view's phi taps, which depend on the light tap, are computed in
the kernels (:mod:`._relative`), never stored.

Weights sum to 1 and are exact on samples; the negative lobes can ring, so the
shading clamps each light's blend at 0. A scattered set (or a store missing a
view-light pair) is refused with a clear error: use ``barycentric``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ParameterError
from ..grids import ANGLE_DECIMALS_DEG, Grid
from . import _kernels, _relative
from .conditions import DirectionProduct, product_table

#: The fewest directions a ring other than the pole may have.
MIN_RING = 3
#: ``cubic`` turns the view by this fraction of each light tap's turn (the
#: relative-azimuth rule; 1 = fully relative, 0 = ``cubic-absolute``'s interpolant).
TURN_FRACTION = 0.5


@dataclasses.dataclass(frozen=True)
class RingSet:
    """Directions grouped into theta rings, laid out for :func:`._kernels.ring_taps`.

    ring_theta, ring_start, ring_count, ring_shift : (R,) per ring (a mirror first
    when the set holds the pole); first : the first real ring; phis, members : (N,)
    """

    ring_theta: np.ndarray
    ring_start: np.ndarray
    ring_count: np.ndarray
    ring_shift: np.ndarray
    first: int
    phis: np.ndarray
    members: np.ndarray

    @classmethod
    def build(cls, dirs: np.ndarray, what: str) -> RingSet:
        """Rings of ``dirs`` (n, 2) theta, phi radians; ParameterError if they are scattered."""
        dirs = np.asarray(dirs, dtype=np.float64)
        key = np.round(np.degrees(dirs[:, 0]), ANGLE_DECIMALS_DEG)
        thetas, counts = np.unique(key, return_counts=True)
        small = [(t, c) for t, c in zip(thetas, counts, strict=True) if t > 0 and c < MIN_RING]
        if small and dirs.shape[0] > 1:
            t, c = small[0]
            raise ParameterError(
                "interp",
                f"cubic needs the {what} directions on theta rings of at least {MIN_RING} "
                f"(theta {t:g} deg has {c}; {len(small)} of {thetas.size} rings are short): "
                "the directions are scattered, use barycentric",
            )
        rings = []  # (theta, member indices sorted by phi, phi shift)
        for t in thetas:
            members = np.flatnonzero(key == t)
            members = members[np.argsort(dirs[members, 1], kind="stable")]
            rings.append((float(dirs[members, 0].mean()) if t > 0 else 0.0, members, 0.0))
        first = 0
        if thetas[0] == 0.0 and len(rings) > 1:
            theta1, members1, _ = rings[1]
            rings.insert(0, (-theta1, members1, np.pi))
            first = 1
        starts = np.cumsum([0] + [r[1].size for r in rings[:-1]])
        members = np.concatenate([r[1] for r in rings]).astype(np.int64)
        return cls(
            ring_theta=np.array([r[0] for r in rings]),
            ring_start=starts.astype(np.int64),
            ring_count=np.array([r[1].size for r in rings], np.int64),
            ring_shift=np.array([r[2] for r in rings]),
            first=first,
            phis=np.ascontiguousarray(dirs[members, 1]),
            members=members,
        )

    def locate(self, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Direction taps (m, 16) int64 and weights (m, 16) float64 of unit vectors (m, 3)."""
        return self.locate_turns(vectors)[:2]

    def locate_turns(self, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`locate` and each tap's turn (m, 16) float64: the query's azimuth minus
        the tap's, radians (:func:`._kernels.ring_taps`)."""
        return _kernels.ring_taps(
            np.ascontiguousarray(vectors, dtype=np.float64),
            self.ring_theta,
            self.ring_start,
            self.ring_count,
            self.ring_shift,
            self.first,
            self.phis,
            self.members,
        )

    def rings_of(self, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The theta part of the taps of unit vectors (m, 3): ring (m,) int64, weights
        (m, 4) of rings ``ring - 1 .. ring + 2``, and phi (m,) (:func:`._relative.view_rings`)."""
        return _relative.view_rings(
            np.ascontiguousarray(vectors, dtype=np.float64), self.ring_theta, self.first
        )

    @property
    def phi_layout(self) -> tuple:
        """(ring_shift, ring_start, ring_count, phis): what the phi taps read."""
        return (self.ring_shift, self.ring_start, self.ring_count, self.phis)


@dataclasses.dataclass(frozen=True)
class CubicAbsolute(DirectionProduct):
    """16 view taps x 16 light taps over the ring sets of the view and light directions,
    each at its own absolute azimuth (``cubic-absolute``)."""

    SET = RingSet
    NAME = "cubic-absolute"

    views: RingSet
    lights: RingSet
    condition_of: np.ndarray  # (n_views, n_lights) int64 condition row

    @classmethod
    def build(cls, grid: Grid) -> CubicAbsolute:
        return cls.from_grid(grid)


@dataclasses.dataclass(frozen=True)
class RelativeTaps:
    """``cubic``'s taps of m queries and L lights, the view's phi taps left to the kernels.

    view_ring : (m,) int64, view_tw : (m, 4) float64, view_phi : (m,) float64 (the
    view's :meth:`RingSet.rings_of`); l_idx, l_w, l_turn : (m, L, 16) the light taps,
    weights and turns to apply (:meth:`RingSet.locate_turns` times the method's
    fraction); views : the view set;
    table : (n_views, n_lights) int64 condition row.
    """

    view_ring: np.ndarray
    view_tw: np.ndarray
    view_phi: np.ndarray
    l_idx: np.ndarray
    l_w: np.ndarray
    l_turn: np.ndarray
    views: RingSet
    table: np.ndarray

    def _parts(self) -> tuple:
        return (
            self.view_ring,
            self.view_tw,
            self.view_phi,
            self.l_idx,
            self.l_w,
            self.l_turn,
            self.views.phi_layout,
        )

    def _ring_rows(self, table: np.ndarray) -> np.ndarray:
        """(n_lights, N) int64 ``table[view, light]`` with views in the rings' layout."""
        return np.ascontiguousarray(table[self.views.members].T)

    def expand(self) -> tuple[np.ndarray, np.ndarray]:
        """Condition taps idx (m, L, 256) int64 and weights (m, L, 256) (unused: weight 0)."""
        return _relative.condition_taps(*self._parts(), self._ring_rows(self.table))

    def used_rows(self, scale: np.ndarray, held: np.ndarray) -> np.ndarray:
        """(n,) bool: the condition rows a lit light's taps read (scale (m, L, C)), but
        for rows ``held`` (n,) bool already (those may be left out)."""
        return _relative.used_rows(*self._parts(), self._ring_rows(self.table), scale, held)

    def shade(self, st, start, row_of, scale, texels, smap) -> np.ndarray:
        """The lights' blend (m, C) float32 at samples ``st`` (m, 2) of these taps' groups
        ``start`` (G + 1,) (:func:`._relative.shade`; ``row_of`` (n,) int64 the texel row
        of each condition read)."""
        return _relative.shade(
            st, start, *self._parts(), self._ring_rows(row_of[self.table]), scale, texels, smap
        )


@dataclasses.dataclass(frozen=True)
class Cubic:
    """``cubic``: the light's 16 ring taps, and for each the view's 16 ring taps at
    the view's azimuth turned by ``turn`` times that light tap's turn (the
    relative-azimuth rule; ``turn`` 0 is ``cubic-absolute``'s interpolant)."""

    views: RingSet
    lights: RingSet
    condition_of: np.ndarray  # (n_views, n_lights) int64 condition row
    turn: float = TURN_FRACTION

    @classmethod
    def build(cls, grid: Grid, turn: float = TURN_FRACTION) -> Cubic:
        return cls(
            RingSet.build(grid.views, "view"),
            RingSet.build(grid.lights, "light"),
            product_table(grid, "cubic"),
            turn,
        )

    def factored(self, view: np.ndarray, light: np.ndarray) -> RelativeTaps:
        """The taps of view (m, 3) and light (m, L, 3) unit vectors (the shading's form)."""
        m, n_lights = light.shape[:2]
        li, lw, lt = self.lights.locate_turns(light.reshape(-1, 3))
        shape = (m, n_lights, li.shape[-1])
        return RelativeTaps(
            *self.views.rings_of(view),
            li.reshape(shape),
            lw.reshape(shape),
            self.turn * lt.reshape(shape),
            self.views,
            self.condition_of,
        )

    def taps(self, view: np.ndarray, light: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Condition taps and weights (m, L, 256) of view (m, 3) and light (m, L, 3)."""
        return self.factored(view, light).expand()
