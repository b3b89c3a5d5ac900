"""Image quilting (Efros & Freeman 2001) on the analysis features.

Patches of side ``patch`` are laid in raster order on a grid with ``overlap``
texels shared between neighbours. Each new patch is drawn at random among the
exemplar positions whose error over the already-filled texels of its window is
within ``(1 + tolerance)`` of the best, then joined to its neighbours along a
minimum-error boundary cut on every side it overlaps.

Output sizes that are not a multiple of the patch step are quilted on a
slightly larger canvas and cropped. A tileable tile is quilted on a torus of
exactly the output size: the patch starts are spread evenly (the step shrinks
a little where needed, so every overlap is at least ``overlap``), the last
column of patches overlaps the first one and the last row the first row.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError
from ..progress import ProgressFn, report
from ._kernels import paste_patch, read_window, window_error
from .mincut import cut_mask
from .overlap import OverlapSearch

if TYPE_CHECKING:
    from .params import SynthesisParams


@dataclasses.dataclass(frozen=True)
class AxisLayout:
    """Where the patches start along one axis and how much they overlap.

    Attributes
    ----------
    starts : (n,) int, first texel of each patch on the canvas
    canvas : int, canvas length (>= the output length; equal when wrapping)
    before : (n,) int, overlap with the previous patch (0 for the first)
    after : (n,) int, overlap with the next patch across the wrap (last only)
    """

    starts: np.ndarray
    canvas: int
    before: np.ndarray
    after: np.ndarray


def axis_layout(length: int, patch: int, overlap: int, wrap: bool) -> AxisLayout:
    """Patch starts covering ``length`` texels (see the module docstring)."""
    step = patch - overlap
    if wrap:
        n = math.ceil(length / step)
        starts = (np.arange(n) * length) // n
        canvas = length
    else:
        n = max(1, math.ceil((length - overlap) / step))
        starts = np.arange(n) * step
        canvas = int(starts[-1]) + patch
    before = np.zeros(n, dtype=np.int64)
    before[1:] = patch - np.diff(starts)
    after = np.zeros(n, dtype=np.int64)
    if wrap:
        after[-1] = patch - (length - starts[-1])
    return AxisLayout(starts.astype(np.int64), canvas, before, after)


def check_patch_fits(feats: np.ndarray, params: SynthesisParams) -> None:
    """Raise :class:`ParameterError` if the patch is larger than the exemplar."""
    h, w = feats.shape[:2]
    if params.patch > min(h, w):
        raise ParameterError(
            "patch",
            f"the patch ({params.patch}) must fit in the exemplar ({w}x{h}); use a smaller --patch",
        )


def place_patches(
    feats: np.ndarray, params: SynthesisParams, progress: ProgressFn | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Quilt a source map and record how much the patches disagreed in the overlaps.

    Parameters
    ----------
    feats : (H, W, K) float32, normalised exemplar features (mean energy 1)
    params : the tile size, patch, overlap, tolerance, seed, tileable

    Returns
    -------
    source_map : (height, width, 2) int32 (row, col) into the exemplar
    overlap_error : (height, width) float32, for each overlap texel the largest
        squared feature distance between the patches that met there, halved
        (so ~1 for unrelated texels); 0 outside the overlaps.
    """
    check_patch_fits(feats, params)
    rng = np.random.default_rng(params.seed)
    p = params.patch
    wrap = params.tileable
    rows_l = axis_layout(params.height, p, params.overlap, wrap)
    cols_l = axis_layout(params.width, p, params.overlap, wrap)
    hc, wc = rows_l.canvas, cols_l.canvas
    canvas = np.zeros((hc, wc, feats.shape[2]), np.float32)
    smap = np.zeros((hc, wc, 2), np.int32)
    filled = np.zeros((hc, wc), bool)
    over = np.zeros((hc, wc), np.float32)
    search = OverlapSearch(feats, p)
    n_rows = rows_l.starts.size
    for i, y0 in enumerate(rows_l.starts):
        for j, x0 in enumerate(cols_l.starts):
            old, known = read_window(canvas, filled, y0, x0, p)
            if known.any():
                err = search.errors(old, known)
                best = float(err.min())
                pool = np.flatnonzero(err.ravel() <= best * (1.0 + params.tolerance))
                qy, qx = divmod(int(pool[rng.integers(pool.size)]), search.nx)
            else:
                qy, qx = int(rng.integers(search.ny)), int(rng.integers(search.nx))
            diff = window_error(old, known, feats, qy, qx)
            widths = (rows_l.before[i], cols_l.before[j], rows_l.after[i], cols_l.after[j])
            take = cut_mask(diff, widths) | ~known
            paste_patch(canvas, smap, filled, over, feats, y0, x0, qy, qx, take, diff)
        report(progress, i + 1, n_rows, "patches")
    return smap[: params.height, : params.width].copy(), over[: params.height, : params.width]


def quilt(
    feats: np.ndarray, params: SynthesisParams, progress: ProgressFn | None = None
) -> np.ndarray:
    """Efros-Freeman quilting: (height, width, 2) int32 source map."""
    return place_patches(feats, params, progress)[0]
