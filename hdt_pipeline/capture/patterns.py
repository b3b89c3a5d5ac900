"""Periodic building blocks for procedural surfaces.

Every pattern is a function of texture coordinates ``(u, v)`` in ``[0, 1)``
sampled at pixel centres, and periodic with period 1 in both, so that a
capture tiles seamlessly. Features are placed on lattices with an integer
number of cells per tile and distances are measured with wrap-around.

Image layout: column ``c`` is ``u = (c + 0.5) / N``; row 0 is the top of the
image and ``v`` points up, so row ``r`` is ``v = 1 - (r + 0.5) / N``.
"""

from __future__ import annotations

import numpy as np

from ..threads import on_one_blas_thread


def pixel_uv(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Texture coordinates of the pixel centres: ``u, v`` (size, size) float64."""
    t = (np.arange(size) + 0.5) / size
    u = np.broadcast_to(t[None, :], (size, size))
    v = np.broadcast_to(1.0 - t[:, None], (size, size))
    return u, v


def wrap(d: np.ndarray) -> np.ndarray:
    """Periodic difference of coordinates, wrapped into [-0.5, 0.5)."""
    return d - np.floor(d + 0.5)


def smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    """Hermite step: 0 below ``e0``, 1 above ``e1``, smooth in between."""
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


@on_one_blas_thread
def band_noise(
    size: int, rng: np.random.Generator, low: int, high: int, slope: float = 1.0
) -> np.ndarray:
    """Tileable noise with energy between ``low`` and ``high`` cycles per tile.

    The random amplitudes are drawn per frequency (not per pixel), so a seed
    gives the same pattern at every ``size``; amplitudes fall as
    ``frequency ** -slope``. Frequencies at or above the Nyquist limit of
    ``size`` are dropped (no aliasing at small sizes).

    Returns
    -------
    (size, size) float64 with zero mean and unit standard deviation.
    """
    k = np.arange(-high, high + 1)
    ku, kv = np.meshgrid(k, k, indexing="xy")  # [b, a]: kv = b (v), ku = a (u)
    radius = np.hypot(ku, kv)
    keep = (radius >= max(low, 1)) & (radius <= min(high, size / 2 - 1))
    coef = rng.standard_normal(ku.shape) + 1j * rng.standard_normal(ku.shape)
    coef = np.where(keep, coef / np.maximum(radius, 1.0) ** slope, 0.0)
    t = (np.arange(size) + 0.5) / size
    e_u = np.exp(2j * np.pi * k[:, None] * t[None, :])  # [a, column]
    e_v = np.exp(2j * np.pi * k[:, None] * (1.0 - t)[None, :])  # [b, row]
    field = np.real(e_v.T @ coef @ e_u)
    field -= field.mean()
    std = field.std()
    return field / std if std > 0 else field


def jittered_points(cells: int, rng: np.random.Generator, jitter: float) -> np.ndarray:
    """One point per cell of a ``cells x cells`` lattice, moved by up to ``jitter`` cells.

    Returns
    -------
    (cells, cells, 2) float64 ``(u, v)`` in [0, 1); ``[j, i]`` is the cell at
    column ``i`` (along u) and row ``j`` (along v).
    """
    j, i = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    offset = rng.uniform(-jitter, jitter, size=(cells, cells, 2))
    pts = np.stack([(i + 0.5 + offset[..., 0]) / cells, (j + 0.5 + offset[..., 1]) / cells], -1)
    return np.mod(pts, 1.0)


def nearest_points(
    u: np.ndarray, v: np.ndarray, points: np.ndarray, count: int = 2
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ``count`` nearest lattice points (from :func:`jittered_points`) of each pixel.

    Searches the 5 x 5 neighbouring cells with wrap-around, which is exact for
    a jitter up to half a cell and a good approximation up to one cell.

    Returns
    -------
    dist : (H, W, count) float64, ascending, in tile units
    du, dv : (H, W, count) float64, wrapped offset from the point to the pixel
    index : (H, W, count) int64, flat lattice index ``j * cells + i`` of the point
    """
    cells = points.shape[0]
    ci = np.floor(u * cells).astype(np.int64)
    cj = np.floor(v * cells).astype(np.int64)
    found = {"dist": [], "du": [], "dv": [], "index": []}
    for dj in range(-2, 3):
        for di in range(-2, 3):
            ii = np.mod(ci + di, cells)
            jj = np.mod(cj + dj, cells)
            p = points[jj, ii]
            du = wrap(u - p[..., 0])
            dv = wrap(v - p[..., 1])
            found["dist"].append(np.hypot(du, dv))
            found["du"].append(du)
            found["dv"].append(dv)
            found["index"].append(jj * cells + ii)
    stacked = {key: np.stack(val, -1) for key, val in found.items()}
    order = np.argsort(stacked["dist"], axis=-1, kind="stable")[..., :count]
    dist, du, dv, index = (
        np.take_along_axis(stacked[key], order, axis=-1) for key in ("dist", "du", "dv", "index")
    )
    return dist, du, dv, index
