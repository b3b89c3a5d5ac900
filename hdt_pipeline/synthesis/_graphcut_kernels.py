"""Numba kernels of :mod:`.graphcut`: the terms of one alpha-expansion move, its penalty
and the index of copy texels it reads (kept up to date where moves changed the map),
and the seam errors of a labelled map.

A source map is held as a *label* per output texel, its copy offset: the texel
``p`` with label ``L`` shows exemplar texel ``p - L`` (modulo the tile on a
torus, so that a copy crossing the tile's edge keeps one label). Every texel of
one verbatim copy has the same label.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._remedy_kernels import copy_blocks_in

#: Seam cost of a term whose texel falls outside the exemplar under one of the labels
#: (the features have unit energy: two unrelated texels are about 1.4 apart).
OUTSIDE = 2.0

#: The 4-neighbour steps, the two forward ones first (each pair of variables once).
_STEPS = ((0, 1), (1, 0), (0, -1), (-1, 0))


@njit(cache=True, inline="always")
def _source(y, x, ly, lx, h, w, ho, wo, wrap):
    """Exemplar texel that output texel (y, x) shows under label (ly, lx), and whether
    it lies inside the (h, w) exemplar."""
    sy = y - ly
    sx = x - lx
    if wrap:
        sy %= ho
        sx %= wo
    return sy, sx, sy >= 0 and sy < h and sx >= 0 and sx < w


@njit(cache=True, inline="always")
def _term(feats, y, x, ay, ax, by, bx, ho, wo, wrap):
    """Distance at output texel (y, x) between what labels a and b show there."""
    h, w, nf = feats.shape
    sy, sx, ok = _source(y, x, ay, ax, h, w, ho, wo, wrap)
    ty, tx, ok2 = _source(y, x, by, bx, h, w, ho, wo, wrap)
    if not (ok and ok2):
        return OUTSIDE
    acc = 0.0
    for k in range(nf):
        d = feats[sy, sx, k] - feats[ty, tx, k]
        acc += d * d
    return math.sqrt(acc)


@njit(cache=True, inline="always")
def _seam(feats, py, px, qy, qx, ay, ax, by, bx, ho, wo, wrap):
    """Kwatra et al.'s cost of neighbours p, q taking labels a, b: 0 when a == b, else
    the two texels' distances between what a and b show there (a metric in the labels)."""
    if ay == by and ax == bx:
        return 0.0
    return _term(feats, py, px, ay, ax, by, bx, ho, wo, wrap) + _term(
        feats, qy, qx, ay, ax, by, bx, ho, wo, wrap
    )


@njit(cache=True, inline="always")
def _step(y, x, dy, dx, ho, wo, wrap):
    """The neighbour of (y, x) one step along (dy, dx), and whether it is in the tile."""
    qy = y + dy
    qx = x + dx
    if wrap:
        return qy % ho, qx % wo, True
    return qy, qx, qy >= 0 and qy < ho and qx >= 0 and qx < wo


@njit(cache=True, nogil=True)
def expansion_terms(feats, lab, ay, ax, by0, bx0, bh, bw, wrap, pen_cur, pen_new, scale):
    """The graph of one alpha-expansion move of label (ay, ax) inside a box of the tile.

    The variables are the box's texels whose label is not alpha yet and that can
    show alpha (its source inside the exemplar); every other texel keeps its
    label. A variable on the sink side takes alpha. The energy is the seam cost
    (:func:`_seam`) over 4-neighbour pairs plus the per-texel penalties of the
    current label and of alpha; it is submodular because the seam cost is a
    metric (Boykov, Veksler & Zabih 2001), so the minimum cut is the best move.

    Parameters
    ----------
    feats : (H, W, K) float32 exemplar features
    lab : (Ho, Wo, 2) int64 labels (module docstring)
    ay, ax : the label alpha
    by0, bx0, bh, bw : the box, its first texel and size; on a torus it may run
        past the tile's edge (texels are taken modulo the tile), otherwise it lies
        inside the tile
    wrap : the tile is a torus
    pen_cur, pen_new : (bh, bw) float64 penalties of each box texel's current label and
        of alpha (zeros for none)
    scale : capacities are the costs times ``scale``, rounded to integers

    Returns
    -------
    nodes : (n, 2) int64 tile texels of the variables, in raster order of the box
    source, sink : (n,) int64 terminal capacities (the cost of taking alpha, of keeping)
    ei, ej, ew : (m,) int64 edges i -> j between variables and their capacities, cut
        when i keeps its label and j takes alpha
    """
    ho, wo = lab.shape[0], lab.shape[1]
    h, w = feats.shape[0], feats.shape[1]
    index = np.full((bh, bw), -1, np.int64)
    nodes = np.empty((bh * bw, 2), np.int64)
    n = 0
    for r in range(bh):
        for c in range(bw):
            y = (by0 + r) % ho if wrap else by0 + r
            x = (bx0 + c) % wo if wrap else bx0 + c
            if lab[y, x, 0] == ay and lab[y, x, 1] == ax:
                continue
            if not _source(y, x, ay, ax, h, w, ho, wo, wrap)[2]:
                continue
            index[r, c] = n
            nodes[n, 0] = y
            nodes[n, 1] = x
            n += 1
    keep = np.zeros(n)
    take = np.zeros(n)
    ei = np.empty(2 * n, np.int64)
    ej = np.empty(2 * n, np.int64)
    ew = np.empty(2 * n, np.int64)
    m = 0
    for r in range(bh):
        for c in range(bw):
            i = index[r, c]
            if i < 0:
                continue
            y, x = nodes[i, 0], nodes[i, 1]
            keep[i] += pen_cur[r, c]
            take[i] += pen_new[r, c]
            a0, a1 = lab[y, x, 0], lab[y, x, 1]
            for s in range(4):
                qy, qx, inside = _step(y, x, _STEPS[s][0], _STEPS[s][1], ho, wo, wrap)
                if not inside:
                    continue
                b0, b1 = lab[qy, qx, 0], lab[qy, qx, 1]
                qr = (qy - by0) % ho if wrap else qy - by0
                qc = (qx - bx0) % wo if wrap else qx - bx0
                j = -1
                if qr >= 0 and qr < bh and qc >= 0 and qc < bw:
                    j = index[qr, qc]
                if j < 0:  # a neighbour that keeps its label: a term of i alone
                    keep[i] += _seam(feats, y, x, qy, qx, a0, a1, b0, b1, ho, wo, wrap)
                    take[i] += _seam(feats, y, x, qy, qx, ay, ax, b0, b1, ho, wo, wrap)
                elif s < 2:  # two variables, once: E = A + (C - A) x_i - C x_j + W (1 - x_i) x_j
                    big_a = _seam(feats, y, x, qy, qx, a0, a1, b0, b1, ho, wo, wrap)
                    big_b = _seam(feats, y, x, qy, qx, a0, a1, ay, ax, ho, wo, wrap)
                    big_c = _seam(feats, y, x, qy, qx, ay, ax, b0, b1, ho, wo, wrap)
                    take[i] += big_c - big_a
                    take[j] -= big_c
                    ei[m] = i
                    ej[m] = j
                    ew[m] = round(max(big_b + big_c - big_a, 0.0) * scale)
                    m += 1
    source = np.empty(n, np.int64)
    sink = np.empty(n, np.int64)
    for i in range(n):
        d = take[i] - keep[i]
        source[i] = round(max(d, 0.0) * scale)
        sink[i] = round(max(-d, 0.0) * scale)
    return nodes[:n], source, sink, ei[:m], ej[:m], ew[:m]


@njit(cache=True, nogil=True)
def label_boxes(keys, order, ho, wo, wrap):
    """Each label's texel count and bounding box, in one pass over its texels.

    Parameters
    ----------
    keys : (Ho Wo,) int64, one integer per label for each texel in raster order
    order : (Ho Wo,) int64, a stable argsort of ``keys`` (each label's texels
        together, in raster order)
    ho, wo : the tile's shape
    wrap : on a torus, each texel's position is taken nearest the label's first
        texel in raster order (a copy is far smaller than the tile)

    Returns
    -------
    uniq, counts : (n,) int64 the labels' keys, ascending, and their texel counts
    lo_y, lo_x, hi_y, hi_x : (n,) int64 the boxes' first and last row and column
    """
    n = 0
    for i in range(order.size):
        if i == 0 or keys[order[i]] != keys[order[i - 1]]:
            n += 1
    uniq = np.empty(n, np.int64)
    counts = np.zeros(n, np.int64)
    lo_y, lo_x = np.empty(n, np.int64), np.empty(n, np.int64)
    hi_y, hi_x = np.empty(n, np.int64), np.empty(n, np.int64)
    u = -1
    fy = fx = 0
    for i in range(order.size):
        y, x = order[i] // wo, order[i] % wo
        if i == 0 or keys[order[i]] != keys[order[i - 1]]:  # the label's first texel
            u += 1
            uniq[u] = keys[order[i]]
            fy, fx = y, x
            lo_y[u], lo_x[u], hi_y[u], hi_x[u] = y, x, y, x
        if wrap:
            y = (y - fy + ho // 2) % ho + fy - ho // 2
            x = (x - fx + wo // 2) % wo + fx - wo // 2
        counts[u] += 1
        lo_y[u], lo_x[u] = min(lo_y[u], y), min(lo_x[u], x)
        hi_y[u], hi_x[u] = max(hi_y[u], y), max(hi_x[u], x)
    return uniq, counts, lo_y, lo_x, hi_y, hi_x


@njit(cache=True, nogil=True)
def _dirty_rectangles(dirty, cell, ho, wo):
    """(n, 4) int64 (y0, x0, height, width): each run of dirty cells along a row of cells
    as one rectangle of the (ho, wo) tile, in raster order."""
    out = np.empty((dirty.size, 4), np.int64)
    n = 0
    for r in range(dirty.shape[0]):
        c = 0
        while c < dirty.shape[1]:
            if dirty[r, c]:
                c1 = c
                while c1 < dirty.shape[1] and dirty[r, c1]:
                    c1 += 1
                y0, x0 = r * cell, c * cell
                out[n, 0], out[n, 1] = y0, x0
                out[n, 2], out[n, 3] = min(cell, ho - y0), min(c1 * cell, wo) - x0
                n += 1
                c = c1
            else:
                c += 1
    return out[:n]


@njit(cache=True, nogil=True)
def refresh_copies(src, side, wrap, dirty, cell, keys, scratch, w, bands, starts, copies):
    """Find the copy texels of a map again where it changed, and index them anew.

    The copy texels are indexed by the exemplar texel they show and by band of rows
    (row ``y`` is in band ``y bands // Ho``): group ``k bands + b`` holds the copies
    of source ``k`` in band ``b``, so that the bands within reach of a texel are
    contiguous (:func:`box_penalties`). Only the dirty cells are looked at again;
    the entries of the other cells are carried over from the old index in order,
    so a refresh costs the cells the moves changed plus a pass over the old index,
    not the tile. From ``keys`` all -1, an empty index and every cell dirty, it
    indexes the whole map.

    Parameters
    ----------
    src : (Ho, Wo, 2) int32 the map's sources
    side, wrap : the copy blocks (:func:`~.repetition.copy_texels`)
    dirty : (ceil(Ho / cell), ceil(Wo / cell)) bool, the cells where a texel's copy
        block may have changed since the last refresh (:func:`mark_changed`); all
        False on return
    cell : the cells' side
    keys : (Ho, Wo) int32, each copy texel's source ``row w + col``, -1 elsewhere, as
        of the old index; rewritten in the dirty cells
    scratch : (Ho, Wo) bool, working space
    w : the exemplar's width
    bands : the bands of rows (:func:`index_bands`)
    starts, copies : the old index: (H w bands + 1,) int64, where each group starts in
        the (c, 2) int32 (row, col) ``copies``

    Returns
    -------
    starts, copies : the new index
    """
    ho, wo = keys.shape
    groups = starts.size - 1
    rects = _dirty_rectangles(dirty, cell, ho, wo)
    delta = np.zeros(groups, np.int64)  # entries each group gains (less those it loses)
    for i in range(rects.shape[0]):
        y0, x0, hh, ww = rects[i]
        copy_blocks_in(src, side, wrap, y0, x0, hh, ww, scratch)
        for y in range(y0, y0 + hh):
            band = y * bands // ho
            for x in range(x0, x0 + ww):
                if keys[y, x] >= 0:
                    delta[keys[y, x] * bands + band] -= 1
                keys[y, x] = src[y, x, 0] * w + src[y, x, 1] if scratch[y, x] else -1
                if keys[y, x] >= 0:
                    delta[keys[y, x] * bands + band] += 1
    new_starts = np.zeros(groups + 1, np.int64)
    for g in range(groups):
        new_starts[g + 1] = new_starts[g] + starts[g + 1] - starts[g] + delta[g]
    out = np.empty((new_starts[groups], 2), np.int32)
    fill = new_starts[:-1].copy()
    for g in range(groups):  # the entries outside the dirty cells, carried over
        for e in range(starts[g], starts[g + 1]):
            if not dirty[copies[e, 0] // cell, copies[e, 1] // cell]:
                out[fill[g], 0], out[fill[g], 1] = copies[e, 0], copies[e, 1]
                fill[g] += 1
    for i in range(rects.shape[0]):  # and those of the dirty cells, found again
        y0, x0, hh, ww = rects[i]
        for y in range(y0, y0 + hh):
            band = y * bands // ho
            for x in range(x0, x0 + ww):
                if keys[y, x] >= 0:
                    g = keys[y, x] * bands + band
                    out[fill[g], 0], out[fill[g], 1] = y, x
                    fill[g] += 1
    dirty[:] = False
    return new_starts, out


@njit(cache=True, nogil=True)
def mark_changed(dirty, cell, ho, wo, y0, x0, hh, ww, grow, wrap):
    """Mark dirty the cells of a move's box (y0, x0, hh, ww) grown by ``grow`` (a texel's
    copy block reaches that far).

    Parameters
    ----------
    dirty : (ceil(Ho / cell), ceil(Wo / cell)) bool (:func:`refresh_copies`)
    cell : the cells' side; ho, wo : the tile's shape
    y0, x0, hh, ww : the box, modulo the tile on a torus (``wrap``), else clipped to it
    grow : texels the box is grown by on each side
    """
    rows = np.zeros(dirty.shape[0], np.bool_)
    cols = np.zeros(dirty.shape[1], np.bool_)
    for t in range(y0 - grow, y0 + hh + grow):
        if wrap or 0 <= t < ho:
            rows[(t % ho) // cell] = True
    for u in range(x0 - grow, x0 + ww + grow):
        if wrap or 0 <= u < wo:
            cols[(u % wo) // cell] = True
    for r in range(rows.size):
        if rows[r]:
            for c in range(cols.size):
                if cols[c]:
                    dirty[r, c] = True


def index_bands(rows: int, reach: float) -> int:
    """Bands of rows for :func:`refresh_copies`: each at least ``reach`` rows tall, so the
    rows within ``reach`` of a texel lie in its band and the two beside it."""
    return max(1, rows // max(math.floor(reach), 1))


@njit(cache=True, inline="always")
def _near_copy(copies, e0, e1, y, x, reach, ho, wo, wrap):
    """Whether a copy texel other than (y, x) among ``copies[e0:e1]`` lies within
    ``reach`` of (y, x)."""
    for e in range(e0, e1):
        qy, qx = copies[e, 0], copies[e, 1]
        if qy == y and qx == x:
            continue
        dy, dx = abs(qy - y), abs(qx - x)
        if wrap:
            dy, dx = min(dy, ho - dy), min(dx, wo - dx)
        if dy * dy + dx * dx <= reach * reach:
            return True
    return False


@njit(cache=True, nogil=True)
def box_penalties(
    lab, ay, ax, by0, bx0, bh, bw, starts, copies, bands, distinct, reach, wrap, weight
):
    """The repetition penalties of a box's texels under their current labels and under alpha.

    A texel ``p`` pays ``weight`` under a label when it would then show a distinctive
    exemplar texel that another copy texel ``q`` shows within ``reach`` (``q`` shows
    the same texel under another label exactly when ``q != p``). Only the bands of
    rows beside ``p`` are visited, so a query costs what lies near it, not what the
    tile holds.

    Parameters
    ----------
    lab : (Ho, Wo, 2) int64 labels
    ay, ax : the label alpha; by0, bx0, bh, bw : the box (as :func:`expansion_terms`)
    starts, copies, bands : the copy texels by source and band (:func:`refresh_copies`)
    distinct : (H, W) bool, the exemplar's distinctive blocks
    reach : float, the near distance of :mod:`.repetition` (:func:`index_bands`)
    wrap : the tile is a torus (distances wrap)

    Returns
    -------
    current, alpha : (bh, bw) float64
    """
    ho, wo = lab.shape[0], lab.shape[1]
    h, w = distinct.shape
    out = np.zeros((2, bh, bw))
    for r in range(bh):
        y = (by0 + r) % ho if wrap else by0 + r
        # the bands within reach: this one and those beside it (contiguous in ``copies``),
        # and on a torus the band across the edge
        band = y * bands // ho
        b0, b1, extra = max(band - 1, 0), min(band + 1, bands - 1), -1
        if wrap and bands <= 3:
            b0, b1 = 0, bands - 1
        elif wrap:
            extra = bands - 1 if band == 0 else (0 if band == bands - 1 else -1)
        for c in range(bw):
            x = (bx0 + c) % wo if wrap else bx0 + c
            for t in range(2):
                ly = lab[y, x, 0] if t == 0 else ay
                lx = lab[y, x, 1] if t == 0 else ax
                sy, sx, ok = _source(y, x, ly, lx, h, w, ho, wo, wrap)
                if not ok or not distinct[sy, sx]:
                    continue
                g = (sy * w + sx) * bands
                if _near_copy(
                    copies, starts[g + b0], starts[g + b1 + 1], y, x, reach, ho, wo, wrap
                ):
                    out[t, r, c] = weight
                elif extra >= 0 and _near_copy(
                    copies, starts[g + extra], starts[g + extra + 1], y, x, reach, ho, wo, wrap
                ):
                    out[t, r, c] = weight
    return out[0], out[1]


@njit(cache=True, nogil=True)
def seam_errors(feats, lab, wrap):
    """The hybrid's overlap error of a labelled map: at each texel, the largest squared
    distance, halved, between what its label and each 4-neighbour's other label show
    there (``OUTSIDE`` squared, halved, where one falls outside); 0 off the seams.

    Returns
    -------
    (Ho, Wo) float32.
    """
    ho, wo = lab.shape[0], lab.shape[1]
    out = np.zeros((ho, wo), np.float32)
    for y in range(ho):
        for x in range(wo):
            for s in range(4):
                qy, qx, inside = _step(y, x, _STEPS[s][0], _STEPS[s][1], ho, wo, wrap)
                if not inside:
                    continue
                if lab[qy, qx, 0] == lab[y, x, 0] and lab[qy, qx, 1] == lab[y, x, 1]:
                    continue
                a0, a1, b0, b1 = lab[y, x, 0], lab[y, x, 1], lab[qy, qx, 0], lab[qy, qx, 1]
                t = _term(feats, y, x, a0, a1, b0, b1, ho, wo, wrap)
                e = 0.5 * t * t
                if e > out[y, x]:
                    out[y, x] = e
    return out
