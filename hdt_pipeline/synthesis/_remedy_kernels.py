"""Numeric kernels of the repetition remedy (numba, compiled once and cached on disk).

The reuse cost of the remedied placements (:func:`~.quilt.reuse_penalty`), and the
copies, the look-alike search and the repeats of the repetition measure
(:func:`~.repetition.copy_texels`, :func:`~.repetition.distinctive_blocks`,
:func:`~.repetition.visible_repetition`). Each gives exactly what the numpy / scipy
code it replaced gave: the first sums integers, the second compares integers, the
third repeats numpy's arithmetic element by element (no fastmath) on the same BLAS
products, the fourth visits the same pairs and counts them in integers. They run on
one thread: each takes a few milliseconds at 512 x 512, and on a loaded machine a
second thread costs more waiting than it saves (``prange`` made them 4-6x slower at a
load average of 5 on 2 cores). They are ``nogil``: the remedy judges one map while a
worker thread places the next (:mod:`.prefetcher`). The former code is the reference
in ``tests/test_synthesis_remedy_kernels.py``.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit


@njit(cache=True, nogil=True)
def shared_area(sources, ny, nx, patch):
    """Texels each candidate window shares with the windows of ``sources``, summed.

    Parameters
    ----------
    sources : (n, 2) int64, the exemplar positions (top-left) of the placed windows
    ny, nx : the candidate positions along rows / columns
    patch : the window side

    Returns
    -------
    (ny, nx) int64: ``sum_n max(patch - |y - sy_n|, 0) * max(patch - |x - sx_n|, 0)``.
    Each term is a separable tent, the double running sum along each axis of nine
    impulses (``(1, -2, 1)`` at ``s - patch + 1, s + 1, s + patch + 1`` per axis): the
    impulses of every source are laid first, then the four running sums (integers,
    exact) over a canvas ``patch`` wider on each side.
    """
    hy, hx = ny + 2 * patch + 1, nx + 2 * patch + 1
    acc = np.zeros((hy, hx), np.int64)
    weight = (1, -2, 1)
    for n in range(sources.shape[0]):
        for a in range(3):
            y = sources[n, 0] + patch + 1 + (a - 1) * patch
            for b in range(3):
                x = sources[n, 1] + patch + 1 + (b - 1) * patch
                acc[y, x] += weight[a] * weight[b]
    for y in range(hy):  # twice along the rows
        slope = 0
        value = 0
        for x in range(hx):
            slope += acc[y, x]
            value += slope
            acc[y, x] = value
    slope_row = np.zeros(hx, np.int64)
    value_row = np.zeros(hx, np.int64)
    for y in range(hy):  # twice along the columns
        for x in range(hx):
            slope_row[x] += acc[y, x]
            value_row[x] += slope_row[x]
            acc[y, x] = value_row[x]
    return acc[patch : patch + ny, patch : patch + nx].copy()


@njit(cache=True, nogil=True)
def nearest_apart_rows(gram, sq, ys, xs, lo, side):
    """Per row of a block of the descriptor distance matrix, the nearest non-overlapping one.

    Parameters
    ----------
    gram : (m, n) float64, the products ``v[lo:lo + m] @ v.T`` of the descriptors
    sq : (n,) float64, the descriptors' squared norms
    ys, xs : (n,) int64, the blocks' centres
    lo : the first row of the block
    side : the block side: two blocks overlap when both centres are closer than it

    Returns
    -------
    (m,) float64: ``max(min_j (sq[i] + sq[j]) - 2 gram[i - lo, j], 0)`` over the ``j``
    whose block does not overlap row ``i``'s; inf where every block overlaps.
    """
    m, n = gram.shape
    out = np.empty(m, np.float64)
    for r in range(m):
        i = lo + r
        best = np.inf
        for j in range(n):
            if abs(ys[i] - ys[j]) < side and abs(xs[i] - xs[j]) < side:
                continue
            d = (sq[i] + sq[j]) - 2.0 * gram[r, j]
            if d < best:
                best = d
        out[r] = max(best, 0.0)
    return out


@njit(cache=True, nogil=True)
def copy_blocks(smap, side, wrap):
    """Texels whose ``side x side`` block (centred) has one displacement ``smap - (y, x)``.

    Parameters
    ----------
    smap : (Ho, Wo, 2) int32 source map
    side : block side; the block of texel ``(y, x)`` spans ``y - side // 2`` to
        ``y - side // 2 + side - 1`` (and the same along the row)
    wrap : blocks wrap around the tile; otherwise those crossing its border are False

    Returns
    -------
    (Ho, Wo) bool (:func:`copy_blocks_in` over the whole tile).
    """
    out = np.zeros((smap.shape[0], smap.shape[1]), np.bool_)
    copy_blocks_in(smap, side, wrap, 0, 0, smap.shape[0], smap.shape[1], out)
    return out


@njit(cache=True, inline="always")
def _same_displacement(smap, y, x, qy, qx):
    """Whether texels (y, x) and (qy, qx) have one displacement ``smap - position``."""
    return smap[y, x, 0] - y == smap[qy, qx, 0] - qy and smap[y, x, 1] - x == smap[qy, qx, 1] - qx


@njit(cache=True, nogil=True)
def copy_blocks_in(smap, side, wrap, y0, x0, hh, ww, out):
    """:func:`copy_blocks` for the texels of one rectangle only, written into ``out``.

    The rectangle's texels are ``(y0 + i, x0 + j)`` for ``i < hh``, ``j < ww``,
    taken modulo the tile when ``wrap`` (then ``y0, x0`` may be negative); otherwise
    it must lie inside the tile. Only the rectangle grown by ``side // 2`` is read,
    so a map changed in a few places is brought up to date at the cost of those
    places. A run of equal displacements is followed along each row of the grown
    rectangle (the windows of ``side`` in one run), then, at each window's centre
    column, down the columns (``side`` rows of such windows with one displacement).

    Parameters
    ----------
    smap : (Ho, Wo, 2) int32 source map
    side, wrap : as :func:`copy_blocks`
    y0, x0, hh, ww : the rectangle
    out : (Ho, Wo) bool, written in the rectangle only
    """
    ho, wo = smap.shape[0], smap.shape[1]
    a = side // 2
    rows = hh + side - 1  # rows of the grown rectangle, from y0 - a
    cols = np.empty(ww + side - 1, np.int64)  # its columns, from x0 - a; -1 outside the tile
    for t in range(cols.size):
        x = x0 - a + t
        cols[t] = x % wo if wrap else (x if 0 <= x < wo else -1)
    across = np.zeros(ww, np.bool_)  # this row's window centred at x0 + j is one run
    run = np.zeros(ww, np.int64)  # per column, rows of one-run windows with one displacement
    last = -1  # the row before, when it was inside the tile
    for i in range(rows):
        y = y0 - a + i
        if wrap:
            y %= ho
        elif y < 0 or y >= ho:
            run[:] = 0
            last = -1
            continue
        n = 0
        for t in range(cols.size):
            x = cols[t]
            if x < 0:
                n = 0
                continue
            n = n + 1 if n > 0 and _same_displacement(smap, y, x, y, cols[t - 1]) else 1
            if t >= side - 1:
                across[t - side + 1] = n >= side
        for j in range(ww):
            x = cols[j + a]
            if not across[j]:
                run[j] = 0
            elif run[j] > 0 and _same_displacement(smap, y, x, last, x):
                run[j] += 1
            else:
                run[j] = 1
            if i >= side - 1:
                out[(y0 + i - side + 1) % ho if wrap else y0 + i - side + 1, x] = run[j] >= side
        last = y


@njit(cache=True, inline="always")
def _displacement(ys, xs, a, b, ho, wo, wrap, period_bin, span):
    """The displacement from copy texel ``a`` to ``b`` up to sign (dy > 0, or dy = 0 and
    dx >= 0; the shortest one on the torus when ``wrap``), and its bin: rows of ``span``
    bins of ``period_bin`` texels, ``dx`` offset to start at 0."""
    dy, dx = ys[b] - ys[a], xs[b] - xs[a]
    if wrap:
        dy = (dy + ho // 2) % ho - ho // 2
        dx = (dx + wo // 2) % wo - wo // 2
    if dy < 0 or (dy == 0 and dx < 0):
        dy, dx = -dy, -dx
    return dy, dx, (dy // period_bin) * span + dx // period_bin + wo // period_bin + 1


@njit(cache=True, nogil=True)
def repeats(sk, ys, xs, shape, wrap, partners, reach, period_bin, min_count):
    """The repeats of the repetition measure: pairs of copy texels showing the same block.

    Parameters
    ----------
    sk : (n,) int, the copy texels' keys (their source, flat) in stable sorted order
    ys, xs : (n,) int64, the copy texels' rows and columns in that order (so that each
        pass reads them in sequence: read through the sort's permutation instead, the
        passes took 5.2 s on a 2048 x 2048 tile of grass against 2.7 s)
    shape : (Ho, Wo), the tile
    wrap : the tile is toroidal
    partners : each texel is paired with up to this many next texels of its key (the
        pairs of the j-th next for j = 1, 2, ... until a j pairs none)
    reach : a pair is near when its displacement's length is at most this
    period_bin : displacements are binned to this many texels
    min_count : a bin holding at least this many pairs is a period

    Returns
    -------
    near, periodic : (Ho, Wo) bool, the texels of the near pairs and of the periodic ones
    top_dy, top_dx : int64, the displacements of the pairs in the fullest bin (the first of
        equal counts; empty when there is no pair)

    Two passes over the pairs, none of them held: the bins' counts, then the marks (the
    numbers the pairs' arrays gave, in O(n) memory: on a 2048 x 2048 plain map of the
    grass photograph those were 23 M pairs of 1.07 M copy texels).
    """
    ho, wo = shape
    n = sk.size
    span = 2 * (wo // period_bin) + 3
    counts = np.zeros(((ho - 1) // period_bin + 1) * span, np.int64)
    near = np.zeros((ho, wo), np.bool_)
    last = 0
    for j in range(1, partners + 1):
        if j >= n:
            break
        hit = False
        for i in range(n - j):
            if sk[i] != sk[i + j]:
                continue
            hit = True
            a, b = i, i + j  # a pair of texels showing one source
            dy, dx, c = _displacement(ys, xs, a, b, ho, wo, wrap, period_bin, span)
            if math.hypot(dy, dx) <= reach:
                near[ys[a], xs[a]] = True
                near[ys[b], xs[b]] = True
            counts[c] += 1
        if not hit:
            break
        last = j
    top = np.argmax(counts)
    top_dy = np.empty(counts[top], np.int64)
    top_dx = np.empty_like(top_dy)
    periodic = np.zeros((ho, wo), np.bool_)
    got = 0
    for j in range(1, last + 1):
        for i in range(n - j):
            if sk[i] != sk[i + j]:
                continue
            a, b = i, i + j
            dy, dx, c = _displacement(ys, xs, a, b, ho, wo, wrap, period_bin, span)
            if counts[c] >= min_count:
                periodic[ys[a], xs[a]] = True
                periodic[ys[b], xs[b]] = True
            if c == top:
                top_dy[got], top_dx[got] = dy, dx
                got += 1
    return near, periodic, top_dy, top_dx
