"""Graph-cut seams (Kwatra et al. 2003) for a placed patch map, wary of repetition.

Quilting cuts each overlap on its own, along a path through a strip a few
texels wide, so its seams form a grid at the patch step and cross whatever
lies in the strips. Here the seams of the whole map are moved at once: every
texel may take the copy offset (*label*) of any copy placed near it, and the
labels are chosen by alpha-expansion moves (Boykov, Veksler & Zabih 2001),
each an exact minimum cut solved by PyMaxflow. The energy is

* Kwatra et al.'s seam cost over 4-neighbour pairs with different labels
  (:func:`~._graphcut_kernels.expansion_terms`): seams go where the two copies
  agree, round objects rather than through them;
* plus ``weight`` for each texel that would show a distinctive exemplar block
  another copy shows within the near distance of :mod:`.repetition`
  (:func:`~._graphcut_kernels.box_penalties`). Moving seams freely merges
  copies into larger ones, and two large copies of the same region close
  together are what the repetition measure (and an eye) catches; the penalty
  keeps the seams that part them.

The penalty reads the map's copy texels as they were at the last refresh (every
:data:`REFRESH` moves). A refresh finds them again only in the :data:`CELL`
cells the moves since the last one changed, and indexes them by source and by
band of rows (:func:`~._graphcut_kernels.refresh_copies`), so that a query reads
only the bands near it (:class:`_CopyIndex`). Found again over the whole tile, the
copies made the cut quadratic in the tile's side: 17 of 55 s at 2048 x 2048.

The result is still a source map (every texel an exemplar texel, so every
condition of the BTF stays coherent). Each label holding at least
:data:`MIN_TEXELS` texels is expanded once, in order of decreasing size, inside
its bounding box grown by :data:`MARGIN`. Deterministic: the moves, their order
and the integer capacities depend on the map alone.
"""

from __future__ import annotations

import numpy as np

from ._graphcut_kernels import (
    box_penalties,
    expansion_terms,
    index_bands,
    label_boxes,
    mark_changed,
    refresh_copies,
    seam_errors,
)
from .repetition import NEAR_FRACTION, copy_side

#: A label is expanded inside its bounding box grown by this many texels.
MARGIN = 8
#: Labels holding fewer texels than this are not expanded (they may still shrink).
MIN_TEXELS = 64
#: The copies the repetition penalty looks at are found again after this many moves.
REFRESH = 128
#: Costs are turned into integer capacities at this resolution.
SCALE = 1000.0
#: The copy texels are found again only in cells of this side that a move changed.
CELL = 32


def labels_of(smap: np.ndarray, wrap: bool) -> np.ndarray:
    """(Ho, Wo, 2) int64 copy offsets ``p - source`` of a (Ho, Wo, 2) source map (modulo
    the tile when ``wrap``). Written in place: no temporary of the tile's size."""
    ho, wo = smap.shape[:2]
    lab = np.empty((ho, wo, 2), np.int64)
    np.subtract(np.arange(ho)[:, None], smap[..., 0], out=lab[..., 0])
    np.subtract(np.arange(wo)[None, :], smap[..., 1], out=lab[..., 1])
    if wrap:
        lab %= np.array([ho, wo], np.int64)
    return lab


def sources_of(lab: np.ndarray, wrap: bool) -> np.ndarray:
    """The (Ho, Wo, 2) int32 source map of labels (the inverse of :func:`labels_of`)."""
    ho, wo = lab.shape[:2]
    src = np.empty((ho, wo, 2), np.int32)
    np.subtract(np.arange(ho)[:, None], lab[..., 0], out=src[..., 0], casting="unsafe")
    np.subtract(np.arange(wo)[None, :], lab[..., 1], out=src[..., 1], casting="unsafe")
    if wrap:
        src %= np.array([ho, wo], np.int32)
    return src


def relocate_seams(
    feats: np.ndarray, smap: np.ndarray, distinct: np.ndarray | None, weight: float, wrap: bool
) -> np.ndarray:
    """The source map with its seams moved by graph cuts (module docstring).

    Parameters
    ----------
    feats : (H, W, K) float32 normalised features
    smap : (Ho, Wo, 2) int32 source map (a patch map: large copies)
    distinct : (H, W) bool, the exemplar's distinctive blocks
        (:func:`~.repetition.distinctive_blocks`); None with no penalty
    weight : the repetition penalty per texel (the features have unit energy: a seam
        between unrelated texels costs about 2.8); 0 = none
    wrap : the tile is a torus

    Returns
    -------
    (Ho, Wo, 2) int32 source map.
    """
    lab = labels_of(smap, wrap)
    # listed before the arrays below are made: finding the labels takes the tile's keys
    # and their sort (64 MB at 2048 x 2048) for a moment
    expanded = list(_expanded_labels(lab, feats.shape[:2], wrap))
    # the sources of ``lab``, kept up to date move by move: recomputing them over the whole
    # tile at every refresh of the copies cost a 2048 x 2048 tile about 7 s of its 60
    src = sources_of(lab, wrap)
    tile = np.array(lab.shape[:2], np.int64)
    penalised = weight > 0 and distinct is not None
    if penalised:
        index = _CopyIndex(lab.shape[:2], distinct.shape, wrap)
        reach = NEAR_FRACTION * max(feats.shape[:2])
    for moves, (ay, ax, first) in enumerate(expanded):
        box = _box(lab, ay, ax, first, wrap)
        if box is None:
            continue
        by0, bx0, bh, bw = box
        pen_cur = pen_new = np.zeros((bh, bw))
        if penalised:
            if moves % REFRESH == 0:
                index.refresh(src)
            pen_cur, pen_new = box_penalties(
                lab, ay, ax, *box, *index.groups, distinct, reach, wrap, weight
            )
        nodes, source, sink, ei, ej, ew = expansion_terms(
            feats, lab, ay, ax, by0, bx0, bh, bw, wrap, pen_cur, pen_new, SCALE
        )
        took = taking_alpha(nodes, source, sink, ei, ej, ew)
        lab[took[:, 0], took[:, 1]] = (ay, ax)
        moved = took - np.array([ay, ax], np.int64)
        src[took[:, 0], took[:, 1]] = moved % tile if wrap else moved
        if penalised and took.size:
            index.changed(box)
    return src


class _CopyIndex:
    """The copy texels of a map being cut, as of its last refresh, by source and band of
    rows (:func:`~._graphcut_kernels.refresh_copies`), and where it changed since.

    Parameters
    ----------
    tile : (Ho, Wo); exemplar : (H, W); wrap : the tile is a torus
    """

    def __init__(self, tile: tuple[int, int], exemplar: tuple[int, int], wrap: bool):
        self.tile, self.exemplar, self.wrap = tile, exemplar, wrap
        self.side = copy_side(exemplar)
        self.keys = np.full(tile, -1, np.int32)
        self.scratch = np.zeros(tile, bool)
        self.dirty = np.ones((-(-tile[0] // CELL), -(-tile[1] // CELL)), bool)
        self.bands = index_bands(tile[0], NEAR_FRACTION * max(exemplar))
        self.starts = np.zeros(exemplar[0] * exemplar[1] * self.bands + 1, np.int64)
        self.copies = np.empty((0, 2), np.int32)

    @property
    def groups(self) -> tuple[np.ndarray, np.ndarray, int]:
        """``starts, copies, bands`` as :func:`~._graphcut_kernels.box_penalties` reads them."""
        return self.starts, self.copies, self.bands

    def changed(self, box) -> None:
        """A move changed labels inside its (y0, x0, height, width) box."""
        mark_changed(self.dirty, CELL, *self.tile, *box, self.side // 2, self.wrap)

    def refresh(self, src: np.ndarray) -> None:
        """Find the copies of the (Ho, Wo, 2) int32 sources ``src`` again where they changed."""
        self.starts, self.copies = refresh_copies(
            src,
            self.side,
            self.wrap,
            self.dirty,
            CELL,
            self.keys,
            self.scratch,
            self.exemplar[1],
            self.bands,
            self.starts,
            self.copies,
        )


def taking_alpha(nodes, source, sink, ei, ej, ew) -> np.ndarray:
    """The minimum cut of one move's graph (:func:`~._graphcut_kernels.expansion_terms`'s
    arrays), by PyMaxflow: the (k, 2) int64 texels of ``nodes`` that take alpha."""
    import maxflow

    if nodes.shape[0] == 0:
        return nodes
    graph = maxflow.Graph[int](nodes.shape[0], ei.size)
    ids = graph.add_nodes(nodes.shape[0])
    graph.add_grid_tedges(ids, source, sink)
    if ei.size:
        graph.add_edges(ei, ej, ew, np.zeros_like(ew))
    graph.maxflow()
    return nodes[graph.get_grid_segments(ids)]


def seam_overlap_error(feats: np.ndarray, smap: np.ndarray, wrap: bool) -> np.ndarray:
    """The hybrid's overlap error of any source map, read off its seams:
    (Ho, Wo) float32 (:func:`~._graphcut_kernels.seam_errors`)."""
    return seam_errors(feats, labels_of(smap, wrap), wrap)


def _expanded_labels(lab: np.ndarray, exemplar: tuple[int, int], wrap: bool):
    """The labels to expand, largest first (ties in label order), as (ly, lx, first):
    ``first`` (y0, x0, height, width) is the bounding box of the label's texels in the
    map as given, on a torus measured from its first texel in raster order (a copy is
    far smaller than the tile). A label only loses texels before its own move, so
    its texels then lie inside ``first``."""
    ho, wo = lab.shape[:2]
    h, w = exemplar
    # one integer per label, in the order of (ly, lx): ly in (-h, ho), lx in (-w, wo)
    keys = ((lab[..., 0] + h) * (wo + w) + lab[..., 1] + w).ravel()
    order = np.argsort(keys, kind="stable")
    uniq, counts, lo_y, lo_x, hi_y, hi_x = label_boxes(keys, order, ho, wo, wrap)
    by_size = np.argsort(-counts, kind="stable")
    for i in by_size[counts[by_size] >= MIN_TEXELS]:
        ly, lx = divmod(int(uniq[i]), wo + w)
        first = (int(lo_y[i]), int(lo_x[i]), int(hi_y[i] - lo_y[i]) + 1, int(hi_x[i] - lo_x[i]) + 1)
        yield ly - h, lx - w, first


def _box(lab: np.ndarray, ay: int, ax: int, first, wrap: bool):
    """(y0, x0, height, width): the bounding box of the label's texels now (inside
    ``first``), grown by :data:`MARGIN`; clipped to the tile, or on a torus at most
    the tile. None when the label holds fewer than :data:`MIN_TEXELS` texels now."""
    ho, wo = lab.shape[:2]
    fy, fx, fh, fw = first
    rows = np.arange(fy, fy + fh) % ho
    cols = np.arange(fx, fx + fw) % wo
    region = lab[rows[:, None], cols[None, :]]
    ys, xs = np.nonzero((region[..., 0] == ay) & (region[..., 1] == ax))
    if ys.size < MIN_TEXELS:
        return None
    y0, x0 = fy + int(ys.min()) - MARGIN, fx + int(xs.min()) - MARGIN
    y1, x1 = fy + int(ys.max()) + MARGIN + 1, fx + int(xs.max()) + MARGIN + 1
    if wrap:
        return y0, x0, min(y1 - y0, ho), min(x1 - x0, wo)
    y0, x0 = max(y0, 0), max(x0, 0)
    return y0, x0, min(y1, ho) - y0, min(x1, wo) - x0
