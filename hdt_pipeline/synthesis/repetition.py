"""Visible repetition: the same exemplar region copied more than once where an eye sees it.

An eye notices repetition when a distinctive piece of the exemplar shows up
twice close together, or again and again at one regular displacement (a
lattice), not when a tile merely reuses exemplar texels (a 512 x 512 tile of a
128 x 128 exemplar uses each one 16 times on average). Both are read off the
source map:

1. **copies**: output texels whose ``side x side`` block (``side`` =
   :data:`COPY_FRACTION` of the exemplar's smaller side, at least
   :data:`MIN_COPY_SIDE`) is a verbatim copy of one exemplar block (the source
   map moves by exactly one texel per texel across it);
2. **distinctive**: only copies of exemplar blocks that have no look-alike
   elsewhere in the exemplar count (:func:`distinctive_blocks`): the cells of
   a brick wall or the letters of a text repeat in the exemplar itself, and an
   eye takes their copies for the texture's own regularity;
3. **repeats**: two such copy texels with the same source show the same
   exemplar block at a displacement ``d`` between them; a repeat is *near*
   when ``|d| <= NEAR_FRACTION x`` the exemplar's larger side, *periodic* when
   its displacement (up to sign, in bins of :data:`PERIOD_BIN` texels) is
   shared by at least :data:`PERIODIC_SHARE` of the tile's texels;
4. the score is the fraction of the tile covered by the blocks of repeated
   copy texels. :data:`VISIBLE` is the score above which a tile counts as
   visibly repetitive, calibrated by looking at tiles (``hdt bench
   synthesize`` keeps them, with their verdicts, in its output).

For another synthesizer's image the source map is recovered from its pixels
(it copies them; see ``benchmarks/synthesize.py``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..threads import on_one_blas_thread
from ._remedy_kernels import copy_blocks, nearest_apart_rows, repeats
from .features import pca_basis

#: A copy block's side as a fraction of the exemplar's smaller side.
COPY_FRACTION = 1.0 / 8.0
#: ... and at least this many texels.
MIN_COPY_SIDE = 6
#: Two copies of one block at most this far apart (fraction of the exemplar's larger side) are near.
NEAR_FRACTION = 1.0
#: A displacement shared by this fraction of the tile's texels is a period.
PERIODIC_SHARE = 0.02
#: Displacements are binned to this many texels when looking for a period (a lattice jitters).
PERIOD_BIN = 4
#: Cells per block side of the coarse block descriptors look-alikes are searched with.
DESCRIPTOR_CELLS = 4
#: Principal components of the texel values the descriptors hold.
DESCRIPTOR_COMPONENTS = 3
#: Blocks are described on a grid of this stride (a texel takes its nearest grid block).
DESCRIPTOR_STRIDE = 2
#: Rows of the descriptor distance matrix computed at a time.
ROW_BLOCK = 512
#: A block whose nearest non-overlapping look-alike is farther than this (squared
#: distance per texel over twice the exemplar's variance) is distinctive.
DISTINCT = 0.03
#: Pairs examined per copy texel: its next partners in the source order.
MAX_PARTNERS = 24
#: Score above which a tile is visibly repetitive (calibrated by looking; see the module docstring).
VISIBLE = 0.22


@dataclasses.dataclass(frozen=True)
class Repetition:
    """What :func:`visible_repetition` measured on one tile.

    Attributes
    ----------
    score : fraction of the tile covered by repeated copies (near or periodic), in [0, 1]
    near : the fraction covered by near repeats alone
    periodic : the fraction covered by periodic repeats alone
    period : the most shared displacement (dy, dx) between repeats, (0, 0) if none
    visible : ``score > VISIBLE``
    """

    score: float
    near: float
    periodic: float
    period: tuple[int, int]
    visible: bool

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def copy_side(exemplar: tuple[int, int]) -> int:
    """Side of the blocks that count as copies for an exemplar of this (H, W)."""
    return max(MIN_COPY_SIDE, round(COPY_FRACTION * min(exemplar)))


def copy_texels(smap: np.ndarray, side: int, wrap: bool) -> np.ndarray:
    """Texels whose ``side x side`` block (centred) is a verbatim exemplar copy.

    Parameters
    ----------
    smap : (Ho, Wo, 2) int32 source map
    side : block side
    wrap : the tile is toroidal (blocks may cross its border)

    Returns
    -------
    (Ho, Wo) bool; outside a toroidal tile, blocks that would cross the border are not
    copies (:func:`~._remedy_kernels.copy_blocks`).
    """
    return copy_blocks(np.ascontiguousarray(smap, dtype=np.int32), side, wrap)


@on_one_blas_thread
def distinctive_blocks(exemplar: np.ndarray, stride: int = DESCRIPTOR_STRIDE) -> np.ndarray:
    """Which exemplar blocks have no look-alike elsewhere in the exemplar.

    Each ``side x side`` block (:func:`copy_side`) is described by the means of
    ``DESCRIPTOR_CELLS^2`` cells of its leading principal components; its
    look-alike is the nearest descriptor (exact search) of a block that does
    not overlap it. The block is distinctive when that look-alike is farther
    than :data:`DISTINCT` (squared distance per cell over twice the
    exemplar's variance), or when every other block overlaps it.

    Parameters
    ----------
    exemplar : (H, W, D) float texel values
    stride : the grid the blocks are described on (the search is quadratic in
        the number of blocks: a larger stride bounds its cost on large exemplars)

    Returns
    -------
    (H, W) bool, indexed by the block's centre texel; blocks are described on
    a grid of stride ``stride`` and each texel takes the nearest one whose
    block lies inside the exemplar.
    """
    from scipy import ndimage

    h, w, d = exemplar.shape
    side = copy_side((h, w))
    flat = exemplar.reshape(-1, d).astype(np.float64)
    mean, axes, _ = pca_basis(flat, DESCRIPTOR_COMPONENTS)
    comps = ((flat - mean) @ axes).reshape(h, w, -1)
    energy = float(np.mean(np.sum(comps**2, axis=-1)))
    cell = max(1, side // DESCRIPTOR_CELLS)
    box = ndimage.uniform_filter(comps, (cell, cell, 1), mode="nearest")
    a = side // 2
    cy, cx = (
        np.clip(np.arange(h), a, max(a, h - side + a)),
        np.clip(np.arange(w), a, max(a, w - side + a)),
    )
    cy, cx = _on_stride(cy, stride), _on_stride(cx, stride)
    ys, xs = np.meshgrid(np.unique(cy), np.unique(cx), indexing="ij")
    ys, xs = ys.ravel(), xs.ravel()
    offs = np.arange(DESCRIPTOR_CELLS) * cell - a + cell // 2
    vec = np.concatenate(
        [box[np.clip(ys + oy, 0, h - 1), np.clip(xs + ox, 0, w - 1)] for oy in offs for ox in offs],
        axis=1,
    )
    near = _nearest_apart(vec, ys, xs, side) / DESCRIPTOR_CELLS**2
    scale = 2.0 * energy if energy > 0 else 1.0
    distinct = near / scale > DISTINCT
    grid = np.zeros((h, w), bool)
    grid[ys, xs] = distinct
    return grid[cy[:, None], cx[None, :]]


def _on_stride(c: np.ndarray, stride: int) -> np.ndarray:
    """Coordinates moved to the nearest multiple of ``stride`` from ``c.min()``."""
    lo, hi = int(c.min()), int(c.max())
    snapped = lo + np.round((c - lo) / stride).astype(np.int64) * stride
    return np.minimum(snapped, lo + ((hi - lo) // stride) * stride)


def _nearest_apart(vec: np.ndarray, ys: np.ndarray, xs: np.ndarray, side: int) -> np.ndarray:
    """Per row of ``vec``, the squared distance to the nearest row whose block does not overlap.

    Exact, by blocks of rows (the descriptors' products of a block at a time, the
    masked minimum in :func:`~._remedy_kernels.nearest_apart_rows`); inf where every
    other block overlaps.
    """
    v = vec.astype(np.float64)
    sq = np.sum(v * v, axis=1)
    ys, xs = ys.astype(np.int64), xs.astype(np.int64)
    out = np.empty(v.shape[0])
    for lo in range(0, v.shape[0], ROW_BLOCK):
        hi = min(lo + ROW_BLOCK, v.shape[0])
        out[lo:hi] = nearest_apart_rows(v[lo:hi] @ v.T, sq, ys, xs, lo, side)
    return out


def distinctive_copies(smap: np.ndarray, distinct: np.ndarray, wrap: bool):
    """The copy texels of distinctive blocks (module docstring, steps 1-2) and their sources.

    Parameters
    ----------
    smap : (Ho, Wo, 2) int32 (row, col) into the exemplar
    distinct : (H, W) bool, the exemplar's distinctive blocks
    wrap : the tile is toroidal

    Returns
    -------
    side : int, the copy block's side (:func:`copy_side`)
    ys, xs : (n,) int64, the copy texels in raster order
    keys : (n,) int64, each one's source as ``row * W + col``
    """
    side = copy_side(distinct.shape)
    copies = copy_texels(smap, side, wrap) & distinct[smap[..., 0], smap[..., 1]]
    ys, xs = np.nonzero(copies)
    keys = smap[ys, xs, 0].astype(np.int64) * distinct.shape[1] + smap[ys, xs, 1]
    return side, ys, xs, keys


def visible_repetition(smap: np.ndarray, distinct: np.ndarray, wrap: bool = False) -> Repetition:
    """Visible repetition of a source map (module docstring).

    Parameters
    ----------
    smap : (Ho, Wo, 2) int32 (row, col) into the exemplar
    distinct : (H, W) bool, the exemplar's distinctive blocks (:func:`distinctive_blocks`)
    wrap : the tile is toroidal (displacements and blocks wrap)

    Returns
    -------
    :class:`Repetition`.
    """
    ho, wo = smap.shape[:2]
    exemplar = distinct.shape
    side, ys, xs, keys = distinctive_copies(smap, distinct, wrap)
    # a stable radix sort where the keys fit 16 bits (an exemplar of up to 65,536 texels)
    small = exemplar[0] * exemplar[1] <= np.iinfo(np.uint16).max + 1
    order = np.argsort(keys.astype(np.uint16) if small else keys, kind="stable")
    near, periodic, top_dy, top_dx = repeats(
        keys[order],
        ys[order],
        xs[order],
        (ho, wo),
        wrap,
        MAX_PARTNERS,
        NEAR_FRACTION * max(exemplar),
        PERIOD_BIN,
        PERIODIC_SHARE * ho * wo,
    )
    cover = [_covered(marked, side, wrap) for marked in (near, periodic)]
    score = float(np.mean(cover[0] | cover[1]))
    period = (int(np.median(top_dy)), int(np.median(top_dx))) if periodic.any() else (0, 0)
    return Repetition(
        score=score,
        near=float(np.mean(cover[0])),
        periodic=float(np.mean(cover[1])),
        period=period,
        visible=score > VISIBLE,
    )


def _covered(marked: np.ndarray, side: int, wrap: bool) -> np.ndarray:
    """(Ho, Wo) bool: the ``side x side`` blocks around the ``marked`` texels."""
    from scipy import ndimage

    mode = "wrap" if wrap else "constant"
    return ndimage.maximum_filter(marked, size=side, mode=mode)
