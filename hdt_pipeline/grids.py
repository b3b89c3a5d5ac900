"""Angular grids: the sets of view and light directions a BTF is sampled on.

Convention (used everywhere in the toolkit)
-------------------------------------------
A direction is given in the local frame of the surface: ``x`` is the texture's
u axis, ``y`` its v axis, ``z`` the normal. ``theta`` is the polar angle from the
normal, ``phi`` the azimuth counter-clockwise from the u axis (towards v), in
``[0, 2 pi)``; ``phi = 0`` where ``theta = 0``. Angles are radians in code and
degrees in files (manifests, JSON summaries).

A *condition* is one (view, light) pair, stored as a row
``(theta_view, phi_view, theta_light, phi_light)``.

Named grids
-----------
``paper127``  phi 0..340 step 20 x theta 10..70 step 10, plus theta 0: 127 directions
``ubo81``     Bonn UBO2003: theta 0/15/30/45/60/75 with 1/6/12/18/20/24 phi: 81
``ubo151``    Bonn UBO2014, the real 151-direction table shipped in ``_data/ubo2014``
``coarse``    theta 0/30/60 with 1/6/12 phi: 19 directions, for demos and tests
``medium``    theta 0/20/40/60/75 with 1/6/12/16/20 phi: 55 directions

``NAME`` is the full product (view x light); ``NAME-light`` keeps the view at the
normal and varies the light only (the paper's light-only 127-image sets).
"""

from __future__ import annotations

import dataclasses
from functools import cache
from importlib import resources
from typing import TYPE_CHECKING

import numpy as np

from .errors import InputError, ParameterError

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

TWO_PI = 2.0 * np.pi

#: Decimals (in degrees) to which two angles are the same direction (dedup, lookups).
ANGLE_DECIMALS_DEG = 4


# --------------------------------------------------------------------------- conversions
def to_vector(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Unit vectors of directions.

    Parameters
    ----------
    theta, phi : (...,) float
        Polar angle from the normal and azimuth from the u axis, radians.

    Returns
    -------
    (..., 3) float64 : ``(sin t cos p, sin t sin p, cos t)``.
    """
    theta = np.asarray(theta, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    return vector_of_trig(np.sin(theta), np.cos(theta), np.cos(phi), np.sin(phi))


def vector_of_trig(
    sin_theta: np.ndarray, cos_theta: np.ndarray, cos_phi: np.ndarray, sin_phi: np.ndarray
) -> np.ndarray:
    """:func:`to_vector` of directions given by the sines and cosines of their angles
    (...,) float64 (the trigonometry done on fewer values, then spread, gives the same
    bits): (..., 3) float64."""
    return np.stack([sin_theta * cos_phi, sin_theta * sin_phi, cos_theta], axis=-1)


def from_vector(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(theta, phi) of vectors in the local frame; they need not be unit length.

    Parameters
    ----------
    v : (..., 3) float

    Returns
    -------
    theta : (...,) float64 in [0, pi]
    phi : (...,) float64 in [0, 2 pi); 0 where the vector is along the normal.
    """
    v = np.asarray(v, dtype=np.float64)
    rho = np.hypot(v[..., 0], v[..., 1])
    theta = np.arctan2(rho, v[..., 2])
    phi = np.mod(np.arctan2(v[..., 1], v[..., 0]), TWO_PI)
    phi = np.where(rho > 1e-12 * np.maximum(np.abs(v[..., 2]), 1e-300), phi, 0.0)
    phi = np.where(phi >= TWO_PI, 0.0, phi)
    return theta, phi


def polar_plane(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Position of directions on the polar plane (azimuthal equidistant projection).

    The paper's Fig. 5 blends neighbours "on the polar plane of the direction":
    the point at radius ``theta`` and angle ``phi``. Distances there are
    the metric for neighbour weights.

    Returns
    -------
    (..., 2) float64 : ``(theta cos phi, theta sin phi)`` (radians).
    """
    theta = np.asarray(theta, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    return np.stack([theta * np.cos(phi), theta * np.sin(phi)], axis=-1)


def wrap_phi(phi: np.ndarray) -> np.ndarray:
    """Azimuth wrapped into [0, 2 pi) (radians)."""
    out = np.mod(np.asarray(phi, dtype=np.float64), TWO_PI)
    return np.where(out >= TWO_PI, 0.0, out)


def angular_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Great-circle angle between unit vectors ``a`` (..., 3) and ``b`` (..., 3), radians."""
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.arctan2(cross, np.sum(a * b, axis=-1))


# --------------------------------------------------------------------------- direction sets
def _rings(thetas_deg: list[float], counts: list[int]) -> np.ndarray:
    """Directions on rings of constant theta, phi evenly spaced from 0; (n, 2) radians."""
    rows = []
    for t, n in zip(thetas_deg, counts, strict=True):
        for k in range(n):
            rows.append((np.radians(t), 0.0 if t == 0 else TWO_PI * k / n))
    return np.asarray(rows, dtype=np.float64)


def _paper127() -> np.ndarray:
    return _rings([0.0, *range(10, 80, 10)], [1] + [18] * 7)


def _ubo81() -> np.ndarray:
    return _rings([0, 15, 30, 45, 60, 75], [1, 6, 12, 18, 20, 24])


def _ubo151() -> np.ndarray:
    raw = resources.files("hdt_pipeline").joinpath("_data/ubo2014/bonn_angles.bin").read_bytes()
    table = np.frombuffer(raw, dtype="<f8").reshape(3, 151)
    theta = np.radians(90.0) - table[1]
    theta = np.where(np.abs(theta) < 1e-9, 0.0, theta)
    phi = np.where(theta == 0.0, 0.0, wrap_phi(table[0]))
    return np.stack([theta, phi], axis=1)


def _coarse() -> np.ndarray:
    return _rings([0, 30, 60], [1, 6, 12])


def _medium() -> np.ndarray:
    return _rings([0, 20, 40, 60, 75], [1, 6, 12, 16, 20])


DIRECTION_SETS = {
    "paper127": _paper127,
    "ubo81": _ubo81,
    "ubo151": _ubo151,
    "coarse": _coarse,
    "medium": _medium,
}


@cache
def _directions_cached(name: str) -> np.ndarray:
    out = DIRECTION_SETS[name]()
    out.setflags(write=False)
    return out


def directions(name: str) -> np.ndarray:
    """The named direction set, (n, 2) float64 ``(theta, phi)`` radians, read-only."""
    if name not in DIRECTION_SETS:
        raise ParameterError(
            "grid", f"unknown direction set {name!r}; expected one of {', '.join(DIRECTION_SETS)}"
        )
    return _directions_cached(name)


# --------------------------------------------------------------------------- grids
@dataclasses.dataclass(frozen=True)
class Grid:
    """A set of (view, light) conditions, factorised into distinct directions.

    Attributes
    ----------
    name : str
    conditions : (n, 4) float64
        ``(theta_view, phi_view, theta_light, phi_light)`` radians, one row a condition.
    views : (n_views, 2) float64
        Distinct view directions ``(theta, phi)``.
    lights : (n_lights, 2) float64
        Distinct light directions.
    view_index, light_index : (n,) int64
        Row of ``views`` / ``lights`` each condition uses.
    """

    name: str
    conditions: np.ndarray
    views: np.ndarray
    lights: np.ndarray
    view_index: np.ndarray
    light_index: np.ndarray

    @property
    def n(self) -> int:
        """Number of conditions."""
        return int(self.conditions.shape[0])

    @property
    def light_only(self) -> bool:
        """True when every condition has the same view direction."""
        return self.views.shape[0] == 1

    def find(self, theta_v: float, phi_v: float, theta_l: float, phi_l: float) -> int:
        """Index of the condition at these angles (radians), or -1 if none."""
        key = _condition_keys(np.array([[theta_v, phi_v, theta_l, phi_l]]))[0]
        hits = np.flatnonzero((_condition_keys(self.conditions) == key).all(axis=1))
        return int(hits[0]) if hits.size else -1


def _direction_keys(d: np.ndarray) -> np.ndarray:
    """Rounded degrees of (theta, phi) rows, phi zeroed at the pole: (n, 2) float64."""
    deg = np.round(np.degrees(np.asarray(d, dtype=np.float64)), ANGLE_DECIMALS_DEG)
    deg[:, 1] = np.where(deg[:, 0] == 0.0, 0.0, np.mod(deg[:, 1], 360.0))
    return deg


def _condition_keys(c: np.ndarray) -> np.ndarray:
    return np.concatenate([_direction_keys(c[:, 0:2]), _direction_keys(c[:, 2:4])], axis=1)


def grid_from_conditions(conditions: np.ndarray, name: str = "manifest") -> Grid:
    """Build a :class:`Grid` from arbitrary condition rows (e.g. read from a manifest).

    Parameters
    ----------
    conditions : (n, 4) float
        Radians. Phi is wrapped into [0, 2 pi) and zeroed where theta = 0.
    """
    c = np.array(conditions, dtype=np.float64).reshape(-1, 4)
    c[:, 1] = np.where(c[:, 0] == 0.0, 0.0, wrap_phi(c[:, 1]))
    c[:, 3] = np.where(c[:, 2] == 0.0, 0.0, wrap_phi(c[:, 3]))
    vkeys, view_index = np.unique(_direction_keys(c[:, 0:2]), axis=0, return_inverse=True)
    lkeys, light_index = np.unique(_direction_keys(c[:, 2:4]), axis=0, return_inverse=True)
    views = np.zeros((vkeys.shape[0], 2))
    lights = np.zeros((lkeys.shape[0], 2))
    views[view_index] = c[:, 0:2]
    lights[light_index] = c[:, 2:4]
    for arr in (c, views, lights):
        arr.setflags(write=False)
    return Grid(
        name=name,
        conditions=c,
        views=views,
        lights=lights,
        view_index=view_index.astype(np.int64).ravel(),
        light_index=light_index.astype(np.int64).ravel(),
    )


def product_grid(views: np.ndarray, lights: np.ndarray, name: str) -> Grid:
    """All (view, light) pairs, view-major: condition ``i * n_lights + j``."""
    nv, nl = views.shape[0], lights.shape[0]
    vi = np.repeat(np.arange(nv), nl)
    li = np.tile(np.arange(nl), nv)
    cond = np.concatenate([views[vi], lights[li]], axis=1)
    return grid_from_conditions(cond, name=name)


GRID_NAMES = tuple(DIRECTION_SETS) + tuple(f"{n}-light" for n in DIRECTION_SETS)


@cache
def grid(name: str) -> Grid:
    """A named grid: ``NAME`` (view x light product) or ``NAME-light`` (view at normal)."""
    base, _, suffix = name.partition("-")
    if base not in DIRECTION_SETS or suffix not in ("", "light"):
        raise ParameterError(
            "grid", f"unknown grid {name!r}; expected one of {', '.join(GRID_NAMES)}"
        )
    dirs = directions(base)
    views = np.zeros((1, 2)) if suffix == "light" else dirs
    return product_grid(views, dirs, name)


# --------------------------------------------------------------------------- neighbours
@dataclasses.dataclass(frozen=True)
class HemisphereIndex:
    """Nearest-direction queries over a set of directions.

    Distances are great-circle angles (radians), computed through a k-d tree on
    unit vectors (chord length is monotone in the angle).
    """

    directions: np.ndarray  # (n, 2) theta, phi
    tree: cKDTree

    @classmethod
    def build(cls, dirs: np.ndarray) -> HemisphereIndex:
        d = np.asarray(dirs, dtype=np.float64).reshape(-1, 2)
        if d.shape[0] == 0:
            raise InputError(None, "cannot index an empty set of directions")
        from scipy.spatial import cKDTree  # scipy only where directions are searched

        return cls(directions=d, tree=cKDTree(to_vector(d[:, 0], d[:, 1])))

    def query(
        self, dirs: np.ndarray, k: int, *, exclude_self: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """The k nearest directions of each query.

        Parameters
        ----------
        dirs : (m, 2) float64 theta, phi radians
        k : int
            Neighbours wanted (capped at the number available).
        exclude_self : bool
            Drop a neighbour at angular distance 0 (the query itself when it is in the set).

        Returns
        -------
        angles : (m, k) float64 radians, ascending
        index : (m, k) int64 rows of ``self.directions``
        """
        q = np.asarray(dirs, dtype=np.float64).reshape(-1, 2)
        n = self.directions.shape[0]
        kk = min(n, k + (1 if exclude_self else 0))
        chord, idx = self.tree.query(to_vector(q[:, 0], q[:, 1]), k=kk)
        chord = np.asarray(chord).reshape(q.shape[0], kk)
        idx = np.asarray(idx, dtype=np.int64).reshape(q.shape[0], kk)
        ang = 2.0 * np.arcsin(np.clip(chord / 2.0, 0.0, 1.0))
        if exclude_self:
            keep = ang > 1e-9
            # keep the first k non-self neighbours per row (stable order)
            order = np.argsort(~keep, axis=1, kind="stable")[:, : min(k, kk)]
            ang = np.take_along_axis(ang, order, axis=1)
            idx = np.take_along_axis(idx, order, axis=1)
        return ang, idx
