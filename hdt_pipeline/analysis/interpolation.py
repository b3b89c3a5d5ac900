"""Neighbour weights on the polar plane: how a condition is blended from its neighbours.

The paper's Fig. 5 interpolates a condition from "the neighbouring samples on
the polar plane of the direction, weighted by their distance". Exactly:

Directions are placed on the polar plane by :func:`hdt_pipeline.grids.polar_plane`
(``(theta cos phi, theta sin phi)``, radians) and distances are Euclidean there.

*Sectors.* Around a direction ``a`` at azimuth ``phi_a`` the plane is cut into
four quarter-planes centred on the local axes: 0 = outward (radial, increasing
theta), 1 = counter-clockwise, 2 = inward, 3 = clockwise. The offset ``p_b - p_a``
at angle ``alpha`` from the outward axis (``phi_a = 0`` at the pole) lies in
sector ``floor((alpha + pi/4) / (pi/2)) mod 4``.

*Neighbours of a direction* among an available set: in each sector, the
nearest available direction, together with every direction tied with it
(relative distance within 1e-9). A sector with no available direction gives no
neighbour, so a direction on the outermost ring (largest theta) has nothing
outward and is interpolated one-sidedly, from inside: that is why the edge of
the grid comes out important. On ``paper127`` an interior direction gets its
inner and outer ring neighbours at the same phi and its two ring neighbours at
phi +- 20 deg; the pole gets the whole theta = 10 deg ring (18 tied directions).

*Neighbours of a condition* ``(v, l)`` of a view x light set: the light
neighbours ``(v, l')`` (``l'`` a neighbour of ``l`` among the lights that view
``v`` has, available) and the view neighbours ``(v', l)`` likewise; the condition
itself is never its own neighbour. A light-only set has one view, hence light
neighbours only.

*Weights.* Inverse distance, each neighbour's distance measured on its own
polar plane (the light plane for ``(v, l')``, the view plane for ``(v', l)``),
normalised to sum 1: ``w_j = (1 / d_j) / sum_k (1 / d_k)``. When no neighbour
exists on either side (possible only for a subset, e.g. reconstructing from the
kept conditions), the condition copies the nearest available condition in the
product metric ``sqrt(d_view^2 + d_light^2)`` (weight 1).

*The cosine factored out*, as the renderer does: captures hold ``cos(theta_light)``,
so each neighbour is divided by its own light cosine and the blend multiplied
by the target's, i.e. ``w_j`` times ``cos(theta_l) / cos(theta_l_j)`` (with the
lookup's horizon guard, :func:`hdt_pipeline.lookup.gains.tap_gains`). On
the procedural materials at 32 px (medium grid; coarse for weave), rebuilding
the dropped half of the conditions, this cut the relative RMSE of the dropped
conditions from 0.31 to 0.029 (towel, adaptive ranking), 0.090 to 0.022 (towel,
greedy), 0.16 to 0.10 (lacquer, adaptive), 0.20 to 0.076 (leather, adaptive),
0.16 to 0.10 (weave, adaptive); it cost on the glossy lacquer with greedy
(0.077 to 0.105), and with a quarter kept on weave and lacquer (greedy).

For an arbitrary query direction (:func:`interpolate_direction`), a query that
coincides with a sample (distance < 1e-12 rad) takes that sample with weight 1,
so interpolation reproduces every sample exactly and never divides by zero.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..grids import Grid, polar_plane
from ..lookup.gains import tap_gains
from . import _kernels

#: Polar-plane distance (radians) under which a query is on a sample.
ON_SAMPLE = 1e-12
N_SECTORS = 4


def _candidates(
    points: np.ndarray, origin: np.ndarray, phi: float, exclude: int = -1
) -> tuple[np.ndarray, np.ndarray]:
    """Rows of :func:`sector_table` for one origin on the polar plane.

    Parameters
    ----------
    points : (m, 2) float64 polar-plane positions
    origin : (2,) float64, the direction whose neighbours are sought
    phi : its azimuth (0 at the pole), fixing the local sector axes
    exclude : a row of ``points`` to leave out (the origin itself), or -1

    Returns
    -------
    cand : (4, m) int64 and cdist : (4, m) float64, nearest first, padded -1 / inf.
    """
    m = points.shape[0]
    off = points - origin
    radial = off[:, 0] * np.cos(phi) + off[:, 1] * np.sin(phi)
    tangential = -off[:, 0] * np.sin(phi) + off[:, 1] * np.cos(phi)
    alpha = np.arctan2(tangential, radial)
    sector = np.floor((alpha + np.pi / 4) / (np.pi / 2)).astype(np.int64) % N_SECTORS
    dist = np.hypot(off[:, 0], off[:, 1])
    rows = np.arange(m)
    cand = np.full((N_SECTORS, m), -1, np.int64)
    cdist = np.full((N_SECTORS, m), np.inf)
    for s in range(N_SECTORS):
        idx = rows[(sector == s) & (rows != exclude)]
        idx = idx[np.lexsort((idx, dist[idx]))]
        cand[s, : idx.size] = idx
        cdist[s, : idx.size] = dist[idx]
    return cand, cdist


def sector_table(dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Candidates of every direction, per sector, nearest first.

    Parameters
    ----------
    dirs : (m, 2) float64 ``(theta, phi)`` radians, distinct directions

    Returns
    -------
    cand : (m, 4, m) int64, other directions in each sector by distance (ties:
        lowest index first), padded with -1
    cdist : (m, 4, m) float64, their polar-plane distances, padded with inf
    """
    dirs = np.asarray(dirs, dtype=np.float64).reshape(-1, 2)
    pts = polar_plane(dirs[:, 0], dirs[:, 1])
    rows = [_candidates(pts, pts[a], dirs[a, 1], exclude=a) for a in range(dirs.shape[0])]
    return np.stack([r[0] for r in rows]), np.stack([r[1] for r in rows])


def idw_weights(distances: np.ndarray) -> np.ndarray:
    """Inverse-distance weights summing to 1: (k,) float64 distances -> (k,) float64.

    Distances below :data:`ON_SAMPLE` take all the weight (shared equally if
    several), so a query on a sample reproduces it exactly. ``k = 0`` gives ``()``.
    """
    d = np.asarray(distances, dtype=np.float64).ravel()
    if d.size == 0:
        return d
    on = d < ON_SAMPLE
    if on.any():
        return on / on.sum()
    inv = 1.0 / d
    return inv / inv.sum()


def interpolate_direction(
    dirs: np.ndarray, theta: float, phi: float, available: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Neighbours and weights of an arbitrary direction among sample directions.

    Parameters
    ----------
    dirs : (m, 2) float64 ``(theta, phi)`` radians, the samples
    theta, phi : the query direction, radians
    available : (m,) bool or None (all), samples that may be used

    Returns
    -------
    index : (k,) int64 rows of ``dirs``, ascending
    weights : (k,) float64, sum 1 (``k = 0`` only when nothing is available)
    """
    dirs = np.asarray(dirs, dtype=np.float64).reshape(-1, 2)
    m = dirs.shape[0]
    avail = np.ones(m, np.bool_) if available is None else np.asarray(available, np.bool_)
    pts = polar_plane(dirs[:, 0], dirs[:, 1])
    q = polar_plane(np.float64(theta), np.float64(phi))
    dist = np.hypot(*(pts - q).T)
    on = avail & (dist < ON_SAMPLE)
    if on.any():
        return np.flatnonzero(on), idw_weights(dist[on])
    cand, cdist = _candidates(pts, q, float(phi) if theta > 0 else 0.0)
    out_idx = np.empty(m, np.int64)
    out_d = np.empty(m, np.float64)
    k = _kernels._side_pick(cand[None], cdist[None], 0, np.arange(m), avail, out_idx, out_d, 0)
    order = np.argsort(out_idx[:k], kind="stable")
    return out_idx[:k][order], idw_weights(out_d[:k][order])


@dataclasses.dataclass(frozen=True)
class Support:
    """Interpolation supports in CSR form.

    Attributes
    ----------
    indptr : (n+1,) int64; condition ``c`` uses entries ``indptr[c]:indptr[c+1]``
        (empty = not interpolated)
    nbr : (nnz,) int64 condition indices
    weight : (nnz,) float32: the neighbour weights (summing to 1 per condition) times
        each neighbour's cosine ratio ``cos(theta_l, target) / cos(theta_l, neighbour)``
    fallback : (n,) bool, the nearest-condition fallback was used
    """

    indptr: np.ndarray
    nbr: np.ndarray
    weight: np.ndarray
    fallback: np.ndarray


@dataclasses.dataclass(frozen=True)
class Neighbourhood:
    """Everything the kernels need to find neighbours of conditions of a grid.

    Attributes
    ----------
    view_index, light_index : (n,) int64, from the grid
    cond_index : (n_views, n_lights) int64, condition of each pair or -1
    vcand, vdist, lcand, ldist : sector tables of views and lights (:func:`sector_table`)
    pv, pl : (n_views, 2), (n_lights, 2) float64 polar-plane positions
    gain : (n,) float64 ``1 / max(cos theta_light, COS_GUARD)`` of each condition
        (:func:`hdt_pipeline.lookup.gains.tap_gains`): the blend is of the
        captures divided by their light cosine, times the target's cosine
    """

    view_index: np.ndarray
    light_index: np.ndarray
    cond_index: np.ndarray
    vcand: np.ndarray
    vdist: np.ndarray
    lcand: np.ndarray
    ldist: np.ndarray
    pv: np.ndarray
    pl: np.ndarray
    gain: np.ndarray

    @classmethod
    def from_grid(cls, grid: Grid) -> Neighbourhood:
        vi = np.ascontiguousarray(grid.view_index, dtype=np.int64)
        li = np.ascontiguousarray(grid.light_index, dtype=np.int64)
        cond_index = np.full((grid.views.shape[0], grid.lights.shape[0]), -1, np.int64)
        cond_index[vi, li] = np.arange(grid.n)
        vcand, vdist = sector_table(grid.views)
        lcand, ldist = sector_table(grid.lights)
        return cls(
            view_index=vi,
            light_index=li,
            cond_index=cond_index,
            vcand=vcand,
            vdist=vdist,
            lcand=lcand,
            ldist=ldist,
            pv=polar_plane(grid.views[:, 0], grid.views[:, 1]),
            pl=polar_plane(grid.lights[:, 0], grid.lights[:, 1]),
            gain=tap_gains(grid.conditions),
        )

    @property
    def n(self) -> int:
        return int(self.view_index.shape[0])

    def kernel_args(self) -> tuple:
        """The arrays in the order the kernels take them."""
        return (
            self.view_index,
            self.light_index,
            self.cond_index,
            self.vcand,
            self.vdist,
            self.lcand,
            self.ldist,
            self.pv,
            self.pl,
            self.gain,
        )

    def supports(self, available: np.ndarray, targets: np.ndarray | None = None) -> Support:
        """Supports of ``targets`` (default: every condition) from the ``available`` ones.

        Parameters
        ----------
        available : (n,) bool, conditions that may be blended
        targets : (t,) int64 conditions to interpolate; the others get an empty support

        Returns
        -------
        :class:`Support` over all n conditions.
        """
        targets = np.arange(self.n) if targets is None else np.asarray(targets, np.int64)
        alive = np.ascontiguousarray(available, dtype=np.bool_)
        idx, wts, cnt, fb = _kernels.supports_padded(targets, *self.kernel_args(), alive)
        counts = np.zeros(self.n, np.int64)
        counts[targets] = cnt
        indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        order = np.argsort(targets, kind="stable")
        used = np.arange(idx.shape[1])[None, :] < cnt[:, None]
        nbr = idx[order][used[order]]
        weight = wts[order][used[order]]
        fallback = np.zeros(self.n, bool)
        fallback[targets] = fb
        return Support(indptr, nbr.astype(np.int64), weight.astype(np.float32), fallback)
