"""Contact sheet of a synthesis: the exemplar beside the tile under a few conditions."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..capture.preview import condition_label
from ..contact_sheet import contact_sheet
from ..store import Store, read_conditions
from ..tiles import gather

#: Conditions shown (evenly spread over the store's condition list).
SHEET_CONDITIONS = 4


def sheet_conditions(n: int, count: int = SHEET_CONDITIONS) -> np.ndarray:
    """Indices of ``min(n, count)`` conditions spread evenly from first to last: (m,) int64."""
    return np.unique(np.round(np.linspace(0, n - 1, min(n, count))).astype(np.int64))


def _on_canvas(img: np.ndarray, height: int, width: int) -> np.ndarray:
    """The exemplar at the tile's scale, centred on a dim neutral (height, width) canvas."""
    h, w, c = img.shape
    H, W = max(h, height), max(w, width)
    out = np.full((H, W, c), 0.3 * float(img.mean()), np.float32)
    y, x = (H - h) // 2, (W - w) // 2
    out[y : y + h, x : x + w] = img
    return out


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
    tiles = gather(texels, smap)
    ho, wo = smap.shape[:2]
    p99 = float(np.percentile(texels, 99.0))
    exposure = -float(np.log2(p99)) if p99 > 0 else 0.0
    images, labels = [], []
    deg = np.degrees(store.conditions[idx])
    for k, c in enumerate(idx):
        label = condition_label(*np.round(deg[k], 1))
        images += [_on_canvas(texels[k], ho, wo), tiles[k]]
        labels += [f"exemplar #{c}: {label}", f"tile {wo}x{ho} #{c}"]
    return contact_sheet(
        images,
        labels,
        path,
        colorspace=store.attrs["colorspace"]["working"],
        columns=2,
        title=title,
        exposure=exposure,
        cell_inches=3.0,
    )
