"""Image quilting (Efros & Freeman 2001) on the analysis features.

Patches of side ``patch`` are laid in raster order on a grid with ``overlap``
texels shared between neighbours. Each new patch is drawn at random among the
exemplar positions whose cost is within ``(1 + tolerance)`` of the best, then
joined to its neighbours along a minimum-error boundary cut on every side it
overlaps. The cost is the error over the already-filled texels of its window
plus, with ``reuse`` > 0, a penalty for taking again an exemplar region that a
patch already placed nearby took (:func:`reuse_penalty`; an occurrence term in
the spirit of Kaspar et al. 2015's spatial uniformity): on a small exemplar the
overlap search alone keeps choosing the same few continuations, and the same
region copied twice close together is the repetition an eye sees first.
With ``reuse`` unset (None, the default) the cost is chosen per exemplar and
tile by :mod:`.remedy`: plain placement on a lattice or when the plain map is
not visibly repetitive, else the lightest cost of a short ladder that removes
the repetition.

With ``jitter``, each row of patches after the first is shifted along by a
random part of the step (:func:`axis_layout`), so that the patch corners do
not line up into a lattice an eye follows across the tile.

Output sizes that are not a multiple of the patch step are quilted on a
slightly larger canvas and cropped. A tileable tile is quilted on a torus of
exactly the output size: the patch starts are spread evenly (the step shrinks
a little where needed, so every overlap is at least ``overlap``), the last
column of patches overlaps the first one and the last row the first row.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError
from ..progress import ProgressFn, report
from ._kernels import paste_patch, read_window, window_error
from ._remedy_kernels import shared_area
from .mincut import cut_mask
from .overlap import OverlapSearch
from .remedy import remedied

if TYPE_CHECKING:
    from .params import SynthesisParams


#: A placed patch is nearby when its centre is at most this many exemplar sides (the larger) away.
REUSE_REACH = 1.0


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


def axis_layout(length: int, patch: int, overlap: int, wrap: bool, shift: int = 0) -> AxisLayout:
    """Patch starts covering ``length`` texels (see the module docstring).

    ``shift`` (in ``[0, patch - overlap)``) moves the layout along by that many
    texels: on a torus every start moves (and the order starts again after the
    wrap); otherwise the first patch stays at 0 and the rest follow a layout of
    ``length - shift`` texels starting at ``shift``, so every overlap stays at
    least ``overlap``.
    """
    step = patch - overlap
    if wrap:
        n = math.ceil(length / step)
        starts = np.sort(((np.arange(n) * length) // n + shift) % length)
        canvas = length
    else:
        n = max(1, math.ceil((length - overlap) / step))
        if shift and n > 1:
            rest = axis_layout(length - shift, patch, overlap, False)
            starts = np.concatenate([[0], rest.starts + shift])
            n = starts.size
        else:
            starts = np.arange(n) * step
        canvas = int(starts[-1]) + patch
    before = np.zeros(n, dtype=np.int64)
    before[1:] = patch - np.diff(starts)
    after = np.zeros(n, dtype=np.int64)
    if wrap:
        after[-1] = patch - (length - starts[-1] + starts[0])
    return AxisLayout(starts.astype(np.int64), canvas, before, after)


def check_patch_fits(feats: np.ndarray, params: SynthesisParams) -> None:
    """Raise :class:`ParameterError` if the patch is larger than the exemplar."""
    h, w = feats.shape[:2]
    if params.patch > min(h, w):
        raise ParameterError(
            "patch",
            f"the patch ({params.patch}) must fit in the exemplar ({w}x{h}); use a smaller --patch",
        )


def reuse_penalty(sources: np.ndarray, shape: tuple[int, int], patch: int) -> np.ndarray:
    """How much of each candidate's exemplar window nearby patches already took.

    Parameters
    ----------
    sources : (n, 2) int, the exemplar positions (top-left) of the nearby placed patches
    shape : (ny, nx), the candidate positions (exemplar size - patch + 1)
    patch : the patch side

    Returns
    -------
    (ny, nx) float64 >= 0: for each candidate, the sum over the nearby patches
    of the area its ``patch x patch`` window shares with theirs, in patch areas
    (1 = the same window once). The shared area is the product of the 1D
    overlaps, so the sum is a product of per-axis overlap tables
    (:func:`_overlap_products`). For a patch side that is a power of two every
    term is a multiple of ``1 / patch^2`` held exactly in float64, and so is their
    sum in any order: the shared texels are then summed as integers
    (:func:`~._remedy_kernels.shared_area`, only where windows overlap) and scaled,
    the same bits.
    """
    if patch & (patch - 1) == 0:
        src = np.ascontiguousarray(sources, dtype=np.int64)
        return shared_area(src, shape[0], shape[1], patch) / float(patch * patch)
    return _overlap_products(sources, shape, patch)


def _overlap_products(sources: np.ndarray, shape: tuple[int, int], patch: int) -> np.ndarray:
    """:func:`reuse_penalty` as a sum of products of per-axis overlap tables (``einsum``'s
    own loops, not BLAS, so that the sum's order and bits do not depend on the thread count)."""
    p = float(patch)
    rows = np.maximum(p - np.abs(np.arange(shape[0])[:, None] - sources[None, :, 0]), 0.0) / p
    cols = np.maximum(p - np.abs(np.arange(shape[1])[:, None] - sources[None, :, 1]), 0.0) / p
    return np.einsum("in,jn->ij", rows, cols)


def _nearby(arr: np.ndarray, y: int, x: int, reach: float, canvas: tuple[int, int], wrap: bool):
    """The exemplar positions of the placed patches whose window centre is within ``reach``.

    ``arr`` (n, 4) int64 holds each placed patch's window (row, col) on the canvas and
    its exemplar source; returns (m, 2) int64.
    """
    dy = np.abs(arr[:, 0] - y)
    dx = np.abs(arr[:, 1] - x)
    if wrap:
        dy, dx = np.minimum(dy, canvas[0] - dy), np.minimum(dx, canvas[1] - dx)
    return arr[dy * dy + dx * dx <= reach * reach, 2:]


def place_patches(
    feats: np.ndarray, params: SynthesisParams, progress: ProgressFn | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Quilt a source map and record how much the patches disagreed in the overlaps.

    Parameters
    ----------
    feats : (H, W, K) float32, normalised exemplar features (mean energy 1)
    params : the tile size, patch, overlap, tolerance, reuse, jitter, seed,
        tileable; ``reuse`` None: chosen by :func:`~.remedy.remedied`

    Returns
    -------
    source_map : (height, width, 2) int32 (row, col) into the exemplar
    overlap_error : (height, width) float32, for each overlap texel the largest
        squared feature distance between the patches that met there, halved
        (so ~1 for unrelated texels); 0 outside the overlaps.
    """
    smap, over, _ = patches_as_run(feats, params, progress)
    return smap, over


def patches_as_run(
    feats: np.ndarray,
    params: SynthesisParams,
    progress: ProgressFn | None = None,
    finish: Callable[[np.ndarray, np.ndarray, SynthesisParams], None] | None = None,
    distinct: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, SynthesisParams]:
    """:func:`place_patches`, and the parameters as run: ``reuse`` and ``jitter`` as
    :func:`~.remedy.remedied` chose them when ``reuse`` is None (running again with
    these gives the same map), else ``params`` itself.

    ``finish(source_map, overlap_error, params)``, where given, completes a placed map
    in place (the hybrid's seam re-synthesis) before the remedy measures it: the rule
    judges the map the method returns (:func:`~.remedy.remedied`). ``distinct``: the
    exemplar's distinctive blocks, where the caller has them already.
    """
    check_patch_fits(feats, params)
    if params.reuse is None:
        smap, over, reuse = remedied(feats, params, _place, finish, progress, distinct)
        as_run = dataclasses.replace(params, reuse=reuse, jitter=params.jitter or reuse > 0)
        return smap, over, as_run
    smap, over = _place(feats, params, progress)
    if finish is not None:
        finish(smap, over, params)
    return smap, over, params


def _place(
    feats: np.ndarray, params: SynthesisParams, progress: ProgressFn | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`place_patches` with an explicit ``params.reuse``."""
    rng = np.random.default_rng(params.seed)
    p = params.patch
    wrap = params.tileable
    rows_l = axis_layout(params.height, p, params.overlap, wrap)
    step = p - params.overlap
    shifts = rng.integers(0, step, rows_l.starts.size) if params.jitter else np.zeros(1, int)
    shifts[0] = 0
    row_cols = [axis_layout(params.width, p, params.overlap, wrap, int(s)) for s in shifts]
    hc, wc = rows_l.canvas, max(c.canvas for c in row_cols)
    canvas = np.zeros((hc, wc, feats.shape[2]), np.float32)
    smap = np.zeros((hc, wc, 2), np.int32)
    filled = np.zeros((hc, wc), bool)
    over = np.zeros((hc, wc), np.float32)
    search = OverlapSearch(feats, p)
    reach = REUSE_REACH * max(feats.shape[:2])
    n_rows = rows_l.starts.size
    # window (row, col) on the canvas and source of each placed patch, in placing order
    placed = np.zeros((n_rows * max(c.starts.size for c in row_cols), 4), np.int64)
    n_placed = 0
    for i, y0 in enumerate(rows_l.starts):
        cols_l = row_cols[i % len(row_cols)]
        for j, x0 in enumerate(cols_l.starts):
            old, known = read_window(canvas, filled, y0, x0, p)
            if known.any():
                cost = search.errors(old, known)
                if params.reuse > 0:
                    near = _nearby(placed[:n_placed], y0, x0, reach, (hc, wc), wrap)
                    # two unrelated texels are 2 apart (unit-energy features)
                    unrelated = 2.0 * float(known.sum())
                    cost = cost + params.reuse * unrelated * reuse_penalty(near, cost.shape, p)
                best = float(cost.min())
                pool = np.flatnonzero(cost.ravel() <= best * (1.0 + params.tolerance))
                qy, qx = divmod(int(pool[rng.integers(pool.size)]), search.nx)
            else:
                qy, qx = int(rng.integers(search.ny)), int(rng.integers(search.nx))
            placed[n_placed] = (y0, x0, qy, qx)
            n_placed += 1
            diff = window_error(old, known, feats, qy, qx)
            widths = (rows_l.before[i], cols_l.before[j], rows_l.after[i], cols_l.after[j])
            take = cut_mask(diff, widths) | ~known
            paste_patch(canvas, smap, filled, over, feats, y0, x0, qy, qx, take, diff)
        report(progress, i + 1, n_rows, "patches")
    return smap[: params.height, : params.width].copy(), over[: params.height, : params.width]


def quilt(
    feats: np.ndarray, params: SynthesisParams, progress: ProgressFn | None = None
) -> tuple[np.ndarray, SynthesisParams]:
    """Efros-Freeman quilting: (height, width, 2) int32 source map, and the parameters as run."""
    smap, _, as_run = patches_as_run(feats, params, progress)
    return smap, as_run
