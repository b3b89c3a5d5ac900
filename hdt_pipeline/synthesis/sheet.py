"""Contact sheet of a synthesis: the exemplar beside the tile under a few conditions."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..capture.preview import condition_label
from ..contact_sheet import display_image, write_sheet
from ..store import Store, read_conditions
from ..tiles import gather

#: Conditions shown (evenly spread over the store's condition list).
SHEET_CONDITIONS = 4


def sheet_conditions(n: int, count: int = SHEET_CONDITIONS) -> np.ndarray:
    """Indices of ``min(n, count)`` conditions spread evenly from first to last: (m,) int64."""
    return np.unique(np.round(np.linspace(0, n - 1, min(n, count))).astype(np.int64))


def _on_canvas(shown: np.ndarray, canvas: np.ndarray, height: int, width: int) -> np.ndarray:
    """The displayed exemplar (h, w, 3) at the tile's scale, centred on a (height, width)
    canvas of the displayed colour ``canvas`` (3,)."""
    h, w, c = shown.shape
    H, W = max(h, height), max(w, width)
    out = np.empty((H, W, c), np.float32)
    out[...] = canvas
    y, x = (H - h) // 2, (W - w) // 2
    out[y : y + h, x : x + w] = shown
    return out


def displayed_cells(
    texels: np.ndarray, smap: np.ndarray, colorspace: str, exposure: float
) -> list[np.ndarray]:
    """The sheet's cells through the display transform, two per condition: the exemplar
    on its canvas, then the tile.

    Each exemplar goes through the transform once: the tile's texels are copies
    of its texels (the source map), so the displayed tile is gathered from the
    displayed exemplar, and the dim neutral canvas (0.3 x the exemplar's mean)
    is one displayed colour. The pixels are those of the scene-linear images
    displayed whole, for a sixteenth of the transform's work (a 512 tile of a
    128 exemplar).

    Parameters
    ----------
    texels : (k, H, W, C) float32, scene-linear in ``colorspace``
    smap : (Ho, Wo, 2) int32
    exposure : stops

    Returns
    -------
    2k arrays (., ., 3) float32 in [0, 1].
    """
    ho, wo = smap.shape[:2]
    cells = []
    for tex in texels:
        shown = display_image(tex, colorspace, exposure)
        grey = np.full((1, 1, tex.shape[2]), 0.3 * float(tex.mean()), np.float32)
        canvas = display_image(grey, colorspace, exposure)[0, 0]
        cells += [_on_canvas(shown, canvas, ho, wo), gather(shown, smap)]
    return cells


def synthesis_sheet(store: Store, smap: np.ndarray, path: str | Path, title: str) -> Path:
    """Write a PNG: one row per condition, exemplar (same scale, centred on grey) then tile.

    Parameters
    ----------
    store : the store the source map indexes
    smap : (Ho, Wo, 2) int32
    path : the PNG
    title : line above the grid

    Returns
    -------
    Path of the PNG.
    """
    idx = sheet_conditions(store.n)
    texels = read_conditions(store, idx)
    ho, wo = smap.shape[:2]
    p99 = float(np.percentile(texels, 99.0))
    exposure = -float(np.log2(p99)) if p99 > 0 else 0.0
    images = displayed_cells(texels, smap, store.attrs["colorspace"]["working"], exposure)
    labels = []
    deg = np.degrees(store.conditions[idx])
    for k, c in enumerate(idx):
        label = condition_label(*np.round(deg[k], 1))
        labels += [f"exemplar #{c}: {label}", f"tile {wo}x{ho} #{c}"]
    return write_sheet(images, labels, path, columns=2, title=title, cell_inches=3.0)
