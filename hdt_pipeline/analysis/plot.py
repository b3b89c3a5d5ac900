"""The importance picture (``analysis/importance.png``), after the paper's Fig. 6.

Directions are drawn on the polar plane (radius theta in degrees, angle phi from
the texture's u axis, counter-clockwise), coloured by interpolation error.
A light-only set gets one panel: every light direction, kept ones ringed in
black. A view x light set gets three: light directions coloured by the error
averaged over views, with the marker area showing the fraction of that light's
conditions kept; the same for view directions; and the whole
error matrix (views x lights) with the kept conditions dotted.
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from ..grids import Grid

CMAP = "viridis"
RING = "red"


def _polar_axes(ax, max_theta_deg: float, title: str) -> None:
    ax.set_aspect("equal")
    step = 10.0 if max_theta_deg <= 90 else 20.0
    for t in np.arange(step, max_theta_deg + 1e-6, step):
        ax.add_patch(Circle((0, 0), t, fill=False, lw=0.5, color="0.8", zorder=0))
        ax.text(0.0, t, f"{t:g}°", fontsize=6, color="0.5", ha="center", va="center")
    lim = max_theta_deg * 1.12
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.axhline(0, lw=0.4, color="0.85", zorder=0)
    ax.axvline(0, lw=0.4, color="0.85", zorder=0)
    ax.annotate("u", (lim * 0.97, 0), fontsize=8, ha="right", va="bottom", color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=9)


def _plane_xy(dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    theta = np.degrees(dirs[:, 0])
    return theta * np.cos(dirs[:, 1]), theta * np.sin(dirs[:, 1])


def _norm(lo: float, hi: float) -> Normalize:
    """Log colour scale when the errors span more than a decade, else linear."""
    if lo > 0 and hi > 10 * lo:
        return LogNorm(lo, hi)
    return Normalize(lo, hi)


def _direction_panel(ax, dirs, value, kept_fraction, norm, title):
    """Directions coloured by ``value``; area grows with ``kept_fraction`` in [0, 1]."""
    x, y = _plane_xy(dirs)
    _polar_axes(ax, float(np.degrees(dirs[:, 0]).max()) or 10.0, title)
    size = 14 + 90 * kept_fraction
    ring = np.where(kept_fraction > 0, 1.2, 0.0)
    return ax.scatter(
        x, y, c=value, s=size, cmap=CMAP, norm=norm, edgecolors=RING, linewidths=ring, zorder=2
    )


def importance_png(grid: Grid, error: np.ndarray, kept: np.ndarray, title: str) -> bytes:
    """Render the picture; returns PNG bytes.

    Parameters
    ----------
    grid : the store's grid (n conditions)
    error : (n,) float64 interpolation error of each condition
    kept : (k,) int64 kept condition indices
    title : first line of the figure title
    """
    is_kept = np.zeros(grid.n, bool)
    is_kept[kept] = True
    if grid.light_only:
        fig = Figure(figsize=(5.6, 5.0), dpi=110)
        ax = fig.subplots()
        norm = _norm(float(error.min()), float(error.max()))
        lights = np.zeros(grid.lights.shape[0])
        frac = np.zeros_like(lights)
        lights[grid.light_index] = error
        frac[grid.light_index] = is_kept
        sc = _direction_panel(
            ax, grid.lights, lights, frac, norm, "light directions (red ring: kept)"
        )
        fig.colorbar(sc, ax=ax, shrink=0.8, label="interpolation error")
    else:
        nv, nl = grid.views.shape[0], grid.lights.shape[0]
        total = np.zeros((nv, nl))
        count = np.zeros((nv, nl))
        keep = np.zeros((nv, nl))
        np.add.at(total, (grid.view_index, grid.light_index), error)
        np.add.at(count, (grid.view_index, grid.light_index), 1)
        np.add.at(keep, (grid.view_index, grid.light_index), is_kept)
        matrix = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        per_light = total.sum(0) / np.maximum(count.sum(0), 1)
        per_view = total.sum(1) / np.maximum(count.sum(1), 1)
        norm = _norm(
            float(min(per_light.min(), per_view.min())), float(max(per_light.max(), per_view.max()))
        )
        fig = Figure(figsize=(15, 5.0), dpi=100)
        axes = fig.subplots(1, 3)
        _direction_panel(
            axes[0],
            grid.lights,
            per_light,
            keep.sum(0) / np.maximum(count.sum(0), 1),
            norm,
            "light directions: mean error over views\n(area: fraction kept)",
        )
        sc = _direction_panel(
            axes[1],
            grid.views,
            per_view,
            keep.sum(1) / np.maximum(count.sum(1), 1),
            norm,
            "view directions: mean error over lights\n(area: fraction kept)",
        )
        fig.colorbar(sc, ax=axes[:2], shrink=0.8, label="mean interpolation error")
        im = axes[2].imshow(
            matrix,
            cmap=CMAP,
            aspect="auto",
            interpolation="nearest",
            norm=_norm(float(np.nanmin(matrix)), float(np.nanmax(matrix))),
        )
        vk, lk = np.nonzero(keep > 0)
        axes[2].scatter(lk, vk, s=2, c=RING, marker="s", linewidths=0)
        axes[2].set_xlabel("light index (by theta, then phi)")
        axes[2].set_ylabel("view index (by theta, then phi)")
        axes[2].set_title("error of every condition (red: kept)", fontsize=9)
        fig.colorbar(im, ax=axes[2], shrink=0.8, label="interpolation error")
    fig.suptitle(f"{title}\nkept {int(is_kept.sum())} of {grid.n} conditions", fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()
