"""``cubic``: separable Catmull-Rom interpolation over directions that lie on theta rings.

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

That is 4 x 4 = 16 direction taps; a condition's taps are the product of its
view taps and its light taps (256, of which the shading skips those of weight
0). Weights sum to 1 and are exact on samples; the negative lobes can ring, so
the shading clamps each light's blend at 0. A scattered set (or a store missing
a view-light pair) is refused with a clear error: use ``barycentric``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ParameterError
from ..grids import ANGLE_DECIMALS_DEG, Grid
from . import _kernels
from .conditions import DirectionProduct

#: The fewest directions a ring other than the pole may have.
MIN_RING = 3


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


@dataclasses.dataclass(frozen=True)
class Cubic(DirectionProduct):
    """16 view taps x 16 light taps over the ring sets of the view and light directions."""

    SET = RingSet
    NAME = "cubic"

    views: RingSet
    lights: RingSet
    condition_of: np.ndarray  # (n_views, n_lights) int64 condition row

    @classmethod
    def build(cls, grid: Grid) -> Cubic:
        return cls.from_grid(grid)
