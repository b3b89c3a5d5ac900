"""Numeric kernels of synthesis (numba, compiled once and cached on disk).

Every kernel takes float32/float64/int32 arrays (never float16) and is
deterministic: loops that run in parallel (``prange``) write independent
outputs only, and the sequential ones visit pixels in the order they are given.
Plain-loop references of each kernel live in ``tests/test_synthesis_kernels.py``.
"""

from __future__ import annotations

import numpy as np

from ..jit import njit, prange


@njit(cache=True, nogil=True)
def overlap_errors_direct(feats, values, offsets, ny, nx):
    """Masked sum of squared differences of a template against every exemplar position.

    Parameters
    ----------
    feats : (H, W, K) float32, the exemplar features
    values : (n, K) float32, the template's known texels
    offsets : (n, 2) int32, their (row, col) inside the patch window
    ny, nx : number of candidate positions along rows / columns

    Returns
    -------
    (ny, nx) float64 : ``E[y, x] = sum_i ||values[i] - feats[y + oy_i, x + ox_i]||^2``.
    """
    n, k = values.shape
    out = np.zeros((ny, nx), np.float64)
    for y in range(ny):
        for x in range(nx):
            acc = 0.0
            for i in range(n):
                fy = y + offsets[i, 0]
                fx = x + offsets[i, 1]
                for c in range(k):
                    d = values[i, c] - feats[fy, fx, c]
                    acc += d * d
            out[y, x] = acc
    return out


@njit(cache=True, nogil=True)
def min_error_path(err):
    """Minimum-cost 8-connected path from the first row to the last (dynamic programming).

    Parameters
    ----------
    err : (R, C) float64, cost of each texel

    Returns
    -------
    (R,) int64 : the column of the path in each row; consecutive columns differ
    by at most 1. Ties prefer the straight step, then left, then right.
    """
    rows, cols = err.shape
    cost = np.empty((rows, cols), np.float64)
    back = np.zeros((rows, cols), np.int64)
    for c in range(cols):
        cost[0, c] = err[0, c]
    for r in range(1, rows):
        for c in range(cols):
            best = cost[r - 1, c]
            arg = c
            if c > 0 and cost[r - 1, c - 1] < best:
                best = cost[r - 1, c - 1]
                arg = c - 1
            if c + 1 < cols and cost[r - 1, c + 1] < best:
                best = cost[r - 1, c + 1]
                arg = c + 1
            cost[r, c] = err[r, c] + best
            back[r, c] = arg
    path = np.empty(rows, np.int64)
    end = 0
    for c in range(1, cols):
        if cost[rows - 1, c] < cost[rows - 1, end]:
            end = c
    path[rows - 1] = end
    for r in range(rows - 1, 0, -1):
        path[r - 1] = back[r, path[r]]
    return path


@njit(cache=True)
def _clamp(v, hi):
    if v < 0:
        return 0
    if v > hi:
        return hi
    return v


@njit(cache=True)
def _neighbour(smap, py, px, wrap):
    """Output texel (py, px) wrapped into the tile when ``wrap``; and whether it is inside."""
    ho, wo = smap.shape[0], smap.shape[1]
    if wrap:
        return py % ho, px % wo, True
    return py, px, 0 <= py < ho and 0 <= px < wo


@njit(cache=True)
def _after(smap, qy, qx, y, x):
    """Whether output texel (qy, qx) comes at or after (y, x) in raster order."""
    wo = smap.shape[1]
    return qy * wo + qx >= y * wo + x


@njit(cache=True)
def broken_neighbours(smap, y, x, cy, cx, wrap, causal):
    """How many of the 8 neighbours of output texel (y, x) source (cy, cx) would not continue.

    A neighbour at offset (dy, dx) is continued when its source is
    ``(cy + dy, cx + dx)``. Neighbours outside the tile (unless ``wrap``) do not
    count, nor, when ``causal``, those at or after (y, x) in raster order (once
    wrapped: across the wrap, the rows below the last one are the first rows,
    already synthesized).

    Returns
    -------
    int in [0, 8].
    """
    ring = np.empty((8, 4), np.int32)
    return _broken(ring, _ring(smap, y, x, wrap, causal, ring), np.int64(cy), np.int64(cx))


@njit(cache=True, nogil=True)
def refine_pixels(smap, feats, kcoh, pixels, radius, wrap, causal, penalty=0.0, dirty=None):
    """Re-choose the source of some output texels by neighbourhood matching (in place).

    For each texel of ``pixels`` in the given order (Gauss-Seidel: later texels
    see earlier updates) the candidates are its current source, the sources of
    its 8 neighbours shifted back by their offset (Ashikhmin coherence) and the
    members of each neighbour's k-coherence set, shifted the same way (Tong et
    al.); candidates outside the exemplar are dropped. The winner minimises the sum
    of squared feature differences over the ``(2 radius + 1)^2`` neighbourhood
    (centre excluded; exemplar coordinates clamped at its border) plus
    ``penalty`` for each of the texel's 8 neighbours (those the neighbourhood
    compares) whose source is not the candidate's exemplar neighbour at the
    same offset (Ashikhmin-style coherence preference); ties keep the earlier
    candidate, so the current source wins a tie.

    Parameters
    ----------
    smap : (Ho, Wo, 2) int32, (row, col) into the exemplar; updated in place
    feats : (H, W, K) float32
    kcoh : (H, W, k) int32, flat indices ``row * W + col`` of similar exemplar texels
    pixels : (n, 2) int32, output texels to visit, in order
    radius : int >= 1
    wrap : bool, toroidal output neighbourhoods (tileable output)
    causal : bool, compare only the neighbours before the texel in raster order
        (rows above, and to its left in its row; with ``wrap``, the wrapped
        position counts, so that the first rows are neighbours of the last):
        Wei-Levoy scan-line synthesis from a noise start, where the texels after
        it are still noise
    penalty : float >= 0, cost of each neighbour a candidate does not continue
        (0 = plain neighbourhood matching)
    dirty : (Ho, Wo) bool or None; where given, texels marked False are skipped
        and the array is updated in place: a texel visited without ``causal``
        becomes False, and a change marks every texel within ``radius`` of it
        True. A texel's choice depends only on the sources within ``radius``
        of it (itself included), so a clean texel would choose again what it
        holds: skipping it changes nothing (start with all True).

    Returns
    -------
    int : number of texels whose source changed.
    """
    h, w, nf = feats.shape
    kk = kcoh.shape[2]
    side = 2 * radius + 1
    # the candidates after the current source: (row, col, proposal number), by bound
    cand = np.empty((9 * (kk + 1), 3), np.int32)
    bound = np.empty(9 * (kk + 1), np.float64)
    # the compared neighbours of the current texel: offsets and their features,
    # gathered once per texel (the same for every candidate)
    offs = np.empty((side * side, 3), np.int32)
    near = np.empty((side * side, nf), np.float32)
    # the exemplar as texel-major rows, and each compared neighbour's offset in them
    # (an interior candidate's neighbour q is row ``cy * W + cx + qoff[q]``)
    rows = feats.reshape(h * w, nf)
    qoff = np.empty(side * side, np.int64)
    # the k-coherence sets as (row, col), divided once rather than per candidate
    krow = np.empty((h, w, kk), np.int32)
    kcol = np.empty((h, w, kk), np.int32)
    for i in range(h):
        for j in range(w):
            for m in range(kk):
                krow[i, j, m] = kcoh[i, j, m] // w
                kcol[i, j, m] = kcoh[i, j, m] % w
    # the 8 neighbours' sources (penalty) and whether each counts
    ring = np.empty((8, 4), np.int32)
    # cheap lower bounds of the distances (:func:`_loses`): the summaries of the
    # exemplar texels and of the compared neighbours' sources
    summ = _summaries(rows)
    nsum = np.empty((side * side, 3), np.float64)
    # candidate de-duplication: seen[flat exemplar index] == t when proposed for texel t
    seen = np.full(h * w, -1, np.int32)
    changed = 0
    for t in range(pixels.shape[0]):
        y = pixels[t, 0]
        x = pixels[t, 1]
        if dirty is not None:
            if not dirty[y, x]:
                continue
            if not causal:
                dirty[y, x] = False
        nn = _window(smap, feats, y, x, radius, wrap, causal, offs, near)
        for q in range(nn):
            qoff[q] = offs[q, 0] * w + offs[q, 1]
        nr = 0
        if penalty > 0.0:
            nr = _ring(smap, y, x, wrap, causal, ring)
        for q in range(nn):
            for c in range(3):
                nsum[q, c] = summ[offs[q, 2], c]
        # the current source is the first candidate (the centre's own, m = -1): none
        # beats a cost of 0 (ties keep the earlier), so a texel that continues all
        # its neighbours exactly is done
        by = smap[y, x, 0]
        bx = smap[y, x, 1]
        best = _cost(rows, h, w, near, offs, qoff, nn, ring, nr, penalty, by, bx, radius, np.inf)
        if best == 0.0:
            continue
        seen[by * w + bx] = t
        # the others, numbered in the order they are proposed, with their penalty (a
        # lower bound of their cost); those already above the best cannot win
        n = 0
        for j in range(9):
            dy = (j + 4) % 9 // 3 - 1
            dx = (j + 4) % 9 % 3 - 1
            py, px, inside = _neighbour(smap, y + dy, x + dx, wrap)
            if not inside:
                continue
            ny = smap[py, px, 0]
            nx = smap[py, px, 1]
            for m in range(-1, kk):
                if m < 0:
                    cy = ny - dy
                    cx = nx - dx
                else:
                    cy = krow[ny, nx, m] - dy
                    cx = kcol[ny, nx, m] - dx
                if cy < 0 or cy >= h or cx < 0 or cx >= w or seen[cy * w + cx] == t:
                    continue
                seen[cy * w + cx] = t
                lb = penalty * _broken(ring, nr, cy, cx) if nr > 0 else 0.0
                if lb <= best:
                    # insertion by lower bound, stable: equal bounds keep their order
                    i = n
                    while i > 0 and bound[i - 1] > lb:
                        for c in range(3):  # element by element: a row store compiles slowly
                            cand[i, c] = cand[i - 1, c]
                        bound[i] = bound[i - 1]
                        i -= 1
                    cand[i, 0] = cy
                    cand[i, 1] = cx
                    cand[i, 2] = n + 1
                    bound[i] = lb
                    n += 1
        # cheapest bound first so that the best drops early and prunes the rest;
        # the winner is still the first proposed among the lowest costs: a
        # candidate proposed before the current winner also wins a tie
        bi = 0
        for i in range(n):
            if bound[i] > best:
                break
            cy = cand[i, 0]
            cx = cand[i, 1]
            limit = best if cand[i, 2] > bi else np.nextafter(best, np.inf)
            if _loses(summ, nsum, offs, qoff, nn, h, w, cy, cx, radius, bound[i], limit):
                continue
            d = _cost(rows, h, w, near, offs, qoff, nn, ring, nr, penalty, cy, cx, radius, limit)
            if d < limit:
                best = d
                bi = cand[i, 2]
                by = cand[i, 0]
                bx = cand[i, 1]
        if by != smap[y, x, 0] or bx != smap[y, x, 1]:
            changed += 1
            smap[y, x, 0] = by
            smap[y, x, 1] = bx
            if dirty is not None:
                _mark(dirty, y, x, radius, wrap)
    return changed


@njit(cache=True, inline="always")
def _compared(offs, qoff, q, cy, cx, h, w, interior):
    """Flat index of the exemplar texel candidate (cy, cx) compares with neighbour q.

    ``row * w + col`` of (cy, cx) + ``offs[q, :2]``, clamped into the (h, w)
    exemplar unless the candidate is ``interior`` (at least radius from the border).
    """
    if interior:
        return cy * w + cx + qoff[q]
    return _clamp(cy + offs[q, 0], h - 1) * w + _clamp(cx + offs[q, 1], w - 1)


@njit(cache=True)
def _cost(rows, h, w, near, offs, qoff, nn, ring, nr, penalty, cy, cx, radius, best):
    """Matching cost of exemplar texel (cy, cx) for the output texel :func:`_window` described.

    ``penalty`` per neighbour of ``ring[:nr]`` it does not continue, plus the
    squared feature distances to ``near[:nn]``, summed in their order; ``rows``
    is the (h, w) exemplar as (h * w, K) float32 rows and ``qoff`` the flat
    offsets of ``offs``. The sum stops once it reaches ``best`` (it only grows:
    the candidate has lost), so the result is exact below ``best`` and some
    value >= ``best`` otherwise.
    """
    d = 0.0
    if nr > 0:
        d = penalty * _broken(ring, nr, cy, cx)
    if d >= best:
        return d
    interior = cy >= radius and cy < h - radius and cx >= radius and cx < w - radius
    for q in range(nn):
        e = _compared(offs, qoff, q, cy, cx, h, w, interior)
        # the neighbour's own source: its term is exactly 0 and d stays as it is
        if e == offs[q, 2]:
            continue
        d += _sq_dist(near, q, rows, e)
        if d >= best:
            break
    return d


#: Relative and absolute slack of :func:`_loses`: far above the rounding of the
#: float32 distances (about 1e-6 relative), so a pruned candidate has truly lost.
_SLACK_REL = 1e-4
_SLACK_ABS = 1e-9


@njit(cache=True)
def _summaries(rows):
    """Per exemplar texel: its first two features and the norm of the others.

    Parameters
    ----------
    rows : (n, K) float32

    Returns
    -------
    (n, 3) float64 : ``f[0], f[1], ||f[2:]||`` (0 for the features K lacks).
    """
    n, nf = rows.shape
    out = np.zeros((n, 3), np.float64)
    for e in range(n):
        for c in range(min(nf, 2)):
            out[e, c] = rows[e, c]
        r = 0.0
        for c in range(2, nf):
            r += float(rows[e, c]) ** 2
        out[e, 2] = np.sqrt(r)
    return out


@njit(cache=True)
def _loses(summ, nsum, offs, qoff, nn, h, w, cy, cx, radius, start, limit):
    """Whether candidate (cy, cx) certainly costs at least ``limit`` (:func:`_cost`).

    A lower bound of each squared distance from the texels' summaries
    (:func:`_summaries`): ``||a - b||^2 >= (a0 - b0)^2 + (a1 - b1)^2 +
    (||a[2:]|| - ||b[2:]||)^2`` (reverse triangle inequality), added to ``start``
    (the candidate's penalty). It prunes only with a slack far above rounding,
    so skipping the exact cost never changes a choice.
    """
    interior = cy >= radius and cy < h - radius and cx >= radius and cx < w - radius
    lb = start
    reach = (limit + _SLACK_ABS) / (1.0 - _SLACK_REL)
    for q in range(nn):
        e = _compared(offs, qoff, q, cy, cx, h, w, interior)
        if e == offs[q, 2]:
            continue
        a = nsum[q, 0] - summ[e, 0]
        b = nsum[q, 1] - summ[e, 1]
        r = nsum[q, 2] - summ[e, 2]
        lb += a * a + b * b + r * r
        if lb >= reach:
            return True
    return False


@njit(cache=True)
def _mark(dirty, y, x, radius, wrap):
    """Mark every texel within ``radius`` of (y, x) (wrapped when ``wrap``) in ``dirty``."""
    for oy in range(-radius, radius + 1):
        for ox in range(-radius, radius + 1):
            qy, qx, inside = _neighbour(dirty, y + oy, x + ox, wrap)
            if inside:
                dirty[qy, qx] = True


@njit(cache=True, fastmath={"reassoc", "contract"})
def _sq_dist(near, q, rows, e):
    """Squared distance of ``near[q]`` and ``rows[e]`` (float32, summed in any order)."""
    acc = np.float32(0.0)
    for c in range(near.shape[1]):
        diff = near[q, c] - rows[e, c]
        acc += diff * diff
    return acc


@njit(cache=True)
def _window(smap, feats, y, x, radius, wrap, causal, offs, near):
    """The neighbours of output texel (y, x) that matching compares, in raster order.

    Fills ``offs[:n]`` (int32 (dy, dx, flat index ``row * W + col`` of their
    current source)) and ``near[:n]`` (float32, the features of those sources)
    and returns n: the ``(2 radius + 1)^2 - 1``
    neighbours, less those outside the tile (unless ``wrap``) and, when
    ``causal``, those at or after (y, x) in raster order once wrapped.
    """
    ho, wo = smap.shape[0], smap.shape[1]
    nf = feats.shape[2]
    n = 0
    for oy in range(-radius, radius + 1):
        qy = y + oy
        if wrap:
            qy %= ho
        elif qy < 0 or qy >= ho:
            continue
        if causal and oy > 0 and not wrap:
            break
        for ox in range(-radius, radius + 1):
            if oy == 0 and ox == 0:
                continue
            qx = x + ox
            if wrap:
                qx %= wo
            elif qx < 0 or qx >= wo:
                continue
            if causal and _after(smap, qy, qx, y, x):
                continue
            gy = smap[qy, qx, 0]
            gx = smap[qy, qx, 1]
            offs[n, 0] = oy
            offs[n, 1] = ox
            offs[n, 2] = gy * feats.shape[1] + gx
            for c in range(nf):
                near[n, c] = feats[gy, gx, c]
            n += 1
    return n


@njit(cache=True)
def _ring(smap, y, x, wrap, causal, ring):
    """The 8 neighbours of (y, x) that :func:`broken_neighbours` counts.

    Fills ``ring[:n]`` with (dy, dx, source row, source col) and returns n.
    """
    n = 0
    for dy in range(-1, 2):
        for dx in range(-1, 2):
            if dy == 0 and dx == 0:
                continue
            py, px, inside = _neighbour(smap, y + dy, x + dx, wrap)
            if not inside or (causal and _after(smap, py, px, y, x)):
                continue
            ring[n, 0] = dy
            ring[n, 1] = dx
            ring[n, 2] = smap[py, px, 0]
            ring[n, 3] = smap[py, px, 1]
            n += 1
    return n


@njit(cache=True)
def _broken(ring, n, cy, cx):
    """How many of the ``n`` neighbours in ``ring`` (:func:`_ring`) (cy, cx) would not continue."""
    broken = 0
    for r in range(n):
        if ring[r, 2] != cy + ring[r, 0] or ring[r, 3] != cx + ring[r, 1]:
            broken += 1
    return broken


@njit(cache=True, inline="always")
def _edge_cost(vals, smap, y, x, e, wrap):
    """Cost of the right (e = 0) or down (e = 1) edge of output texel (y, x) (:func:`seam_costs`).

    Returns
    -------
    cost : float, 0 where the edge is continuous
    valid : bool, whether the edge exists
    """
    ho, wo = smap.shape[0], smap.shape[1]
    h, w, nd = vals.shape
    ey = 1 if e == 1 else 0
    ex = 1 - ey
    qy = y + ey
    qx = x + ex
    if qy >= ho or qx >= wo:
        if not wrap:
            return 0.0, False
        qy %= ho
        qx %= wo
    ay = smap[y, x, 0]
    ax = smap[y, x, 1]
    by = smap[qy, qx, 0]
    bx = smap[qy, qx, 1]
    if by == ay + ey and bx == ax + ex:
        return 0.0, True
    total = 0.0
    terms = 0
    if ay + ey < h and ax + ex < w:
        for c in range(nd):
            d = vals[by, bx, c] - vals[ay + ey, ax + ex, c]
            total += d * d
        terms += 1
    if by - ey >= 0 and bx - ex >= 0:
        for c in range(nd):
            d = vals[ay, ax, c] - vals[by - ey, bx - ex, c]
            total += d * d
        terms += 1
    if terms > 0:
        return total / terms, True
    return 0.0, True


@njit(cache=True, parallel=True)
def seam_costs(vals, smap, wrap):
    """Cost of every right and down edge of a source map (0 where it is continuous).

    An edge from output texel p to its neighbour q = p + e is continuous when
    ``S(q) = S(p) + e``. Otherwise its cost is the mean of
    ``||V[S(q)] - V[S(p) + e]||^2`` and ``||V[S(p)] - V[S(q) - e]||^2`` over the
    terms whose exemplar position exists: how far the texel that is there is
    from the one the exemplar would have put there.

    Parameters
    ----------
    vals : (H, W, D) float32, exemplar texel values (e.g. several conditions stacked)
    smap : (Ho, Wo, 2) int32
    wrap : bool, include the edges that wrap around the tile

    Returns
    -------
    cost : (2, Ho, Wo) float64, [0] right edges, [1] down edges
    valid : (2, Ho, Wo) bool, edges that exist (the last column/row only when ``wrap``)
    """
    ho, wo = smap.shape[0], smap.shape[1]
    cost = np.zeros((2, ho, wo), np.float64)
    valid = np.zeros((2, ho, wo), np.bool_)
    for y in prange(ho):
        for x in range(wo):
            for e in range(2):
                cost[e, y, x], valid[e, y, x] = _edge_cost(vals, smap, y, x, e, wrap)
    return cost, valid


@njit(cache=True, parallel=True)
def seam_sums(vals, smap, wrap):
    """Per output row, the summed cost of its right and down edges and how many exist.

    The same costs as :func:`seam_costs` without the (2, Ho, Wo) arrays: memory
    O(Ho) whatever the tile size.

    Returns
    -------
    total : (Ho,) float64, sum of the edge costs of row y
    count : (Ho,) int64, number of edges of row y that exist
    """
    ho, wo = smap.shape[0], smap.shape[1]
    total = np.zeros(ho, np.float64)
    count = np.zeros(ho, np.int64)
    for y in prange(ho):
        acc = 0.0
        n = 0
        for x in range(wo):
            for e in range(2):
                c, ok = _edge_cost(vals, smap, y, x, e, wrap)
                if ok:
                    acc += c
                    n += 1
        total[y] = acc
        count[y] = n
    return total, count


@njit(cache=True)
def continuity(smap, wrap):
    """Which right / down edges of a source map are continuous, and which exist.

    Returns
    -------
    continuous : (2, Ho, Wo) bool, [0] right edges, [1] down edges
    valid : (2, Ho, Wo) bool, edges that exist (the last column/row only when ``wrap``)
    """
    ho, wo = smap.shape[0], smap.shape[1]
    cont = np.zeros((2, ho, wo), np.bool_)
    valid = np.zeros((2, ho, wo), np.bool_)
    for y in range(ho):
        for x in range(wo):
            for e in range(2):
                qy = y + e
                qx = x + 1 - e
                if qy >= ho or qx >= wo:
                    if not wrap:
                        continue
                    qy %= ho
                    qx %= wo
                valid[e, y, x] = True
                cont[e, y, x] = smap[qy, qx, 0] == smap[y, x, 0] + e and (
                    smap[qy, qx, 1] == smap[y, x, 1] + 1 - e
                )
    return cont, valid


@njit(cache=True)
def _root(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@njit(cache=True)
def coherent_labels(smap, wrap):
    """Connected regions of texels joined by continuous edges (union-find).

    Returns
    -------
    (Ho, Wo) int32 labels 0, 1, ... numbered in raster order of each region's
    first texel (deterministic).
    """
    ho, wo = smap.shape[0], smap.shape[1]
    cont, _ = continuity(smap, wrap)
    parent = np.arange(ho * wo).astype(np.int32)
    for y in range(ho):
        for x in range(wo):
            for e in range(2):
                if cont[e, y, x]:
                    a = _root(parent, y * wo + x)
                    b = _root(parent, ((y + e) % ho) * wo + (x + 1 - e) % wo)
                    if a < b:
                        parent[b] = a
                    elif b < a:
                        parent[a] = b
    labels = np.empty((ho, wo), np.int32)
    first = np.full(ho * wo, -1, np.int32)
    n = 0
    for i in range(ho * wo):
        r = _root(parent, i)
        if first[r] < 0:
            first[r] = n
            n += 1
        labels[i // wo, i % wo] = first[r]
    return labels


#: Relative margin by which :func:`nearest_patch_ssd`'s mean bound must exceed the best
#: SSD before a position is skipped: far above float32 rounding of the SSD, so a skipped
#: position could never have become the best.
MEAN_BOUND_MARGIN = 1e-4


@njit(cache=True, fastmath={"reassoc", "contract"})
def _patch_row_ssd(queries, i, r, c, exemplar, y, x):
    """``||queries[i, r, c] - exemplar[y, x]||^2`` (float32, summed in any order)."""
    acc = np.float32(0.0)
    for d in range(exemplar.shape[2]):
        diff = queries[i, r, c, d] - exemplar[y, x, d]
        acc += diff * diff
    return acc


@njit(cache=True, parallel=True)
def nearest_patch_ssd(exemplar, queries, start, ex_means, q_means):
    """Exact nearest exemplar patch of each query patch (sum of squared differences).

    The search first tries the guesses ``start`` (e.g. where the source map says
    the patch's corners came from), skips a position whose quarter means alone
    prove it no nearer than the best so far (over each of four disjoint blocks of
    side ``P // 2`` in the patch, at offsets 0 and ``P // 2``,
    ``SSD >= (P // 2)^2 |mean_q - mean_e|^2``; with a margin
    of :data:`MEAN_BOUND_MARGIN` for rounding, so the result is the full scan's),
    and abandons a position as soon as its partial sum reaches the best: coherent
    patches cost almost nothing and a patch across a seam is bounded early by the
    copy on either side of it.

    Parameters
    ----------
    exemplar : (H, W, D) float32
    queries : (n, P, P, D) float32
    start : (n, S, 2) int64, positions to try first per query (clipped into range)
    ex_means : (H - P // 2 + 1, W - P // 2 + 1, D) float64, the mean of every
        block of side ``P // 2`` of the exemplar (:func:`~.metrics.patch_means`)
    q_means : (n, 2, 2, D) float64, the means of each query's four blocks

    Returns
    -------
    (n,) float64 : the smallest SSD over all (H - P + 1) x (W - P + 1) positions.
    """
    h, w = exemplar.shape[:2]
    n, p = queries.shape[0], queries.shape[1]
    ny = h - p + 1
    nx = w - p + 1
    nd = exemplar.shape[2]
    half = p // 2
    guesses = start.shape[1]
    bound_scale = half * half * (1.0 - MEAN_BOUND_MARGIN)
    out = np.empty(n, np.float64)
    for i in prange(n):
        q = np.int64(i)  # one callee signature (a prange index is uint64 in the body)
        best = np.inf
        for t in range(ny * nx + guesses):
            if t < guesses:
                y = min(max(start[i, t, 0], 0), ny - 1)
                x = min(max(start[i, t, 1], 0), nx - 1)
            else:
                y = (t - guesses) // nx
                x = (t - guesses) % nx
                gap = 0.0
                for a in range(2):
                    for b in range(2):
                        for d in range(nd):
                            diff = q_means[i, a, b, d] - ex_means[y + a * half, x + b * half, d]
                            gap += diff * diff
                if gap * bound_scale >= best:
                    continue
            acc = 0.0
            for r in range(p):
                for c in range(p):
                    acc += _patch_row_ssd(queries, q, r, c, exemplar, y + r, x + c)
                if acc >= best:
                    break
            if acc < best:
                best = acc
            if best == 0.0:  # nothing beats an exact copy
                break
        out[i] = best
    return out


@njit(cache=True, nogil=True)
def combine_spectra(s_hat, f_hat, q_hat):
    """Spectrum of the masked SSD: ``conj(S_K) Q - 2 sum_k conj(S_k) F_k``.

    Parameters
    ----------
    s_hat : (K + 1, H, Wf) complex64, spectra of the masked template channels
        (0..K-1) and of the mask (K)
    f_hat : (K, H, Wf) complex64, spectra of the exemplar channels
    q_hat : (H, Wf) complex64, spectrum of the exemplar's squared norm

    Returns
    -------
    (H, Wf) complex64. Each row's cross sums run over the channels in the outer loop
    (contiguous inner loops, twice as fast) and add in channel order, as a sum per
    element would.
    """
    nk, h, wf = f_hat.shape
    out = np.empty((h, wf), np.complex64)
    cross = np.empty(wf, np.complex64)
    for y in range(h):
        cross[:] = 0.0
        for k in range(nk):
            for x in range(wf):
                cross[x] += np.conj(s_hat[k, y, x]) * f_hat[k, y, x]
        for x in range(wf):
            out[y, x] = np.conj(s_hat[nk, y, x]) * q_hat[y, x] - np.float32(2.0) * cross[x]
    return out


@njit(cache=True, nogil=True)
def read_window(canvas, filled, y0, x0, p):
    """The (p, p) window at (y0, x0) of a canvas, wrapping around its edges.

    Returns
    -------
    old : (p, p, K) float32, the canvas features there
    known : (p, p) bool, which of them are already filled
    """
    hc, wc, nk = canvas.shape
    old = np.empty((p, p, nk), np.float32)
    known = np.empty((p, p), np.bool_)
    for r in range(p):
        y = (y0 + r) % hc
        for c in range(p):
            x = (x0 + c) % wc
            known[r, c] = filled[y, x]
            for k in range(nk):
                old[r, c, k] = canvas[y, x, k]
    return old, known


@njit(cache=True, nogil=True)
def window_error(old, known, feats, qy, qx):
    """Per-texel squared distance between a window and the exemplar patch at (qy, qx).

    Returns
    -------
    (p, p) float64, 0 where ``known`` is False.
    """
    p, _, nk = old.shape
    out = np.zeros((p, p), np.float64)
    for r in range(p):
        for c in range(p):
            if known[r, c]:
                acc = 0.0
                for k in range(nk):
                    d = old[r, c, k] - feats[qy + r, qx + c, k]
                    acc += d * d
                out[r, c] = acc
    return out


@njit(cache=True, nogil=True)
def paste_patch(canvas, smap, filled, over, feats, y0, x0, qy, qx, take, err):
    """Write the exemplar patch at (qy, qx) into the window at (y0, x0) (wrapping).

    Texels where ``take`` is True get the patch's features and source; every
    texel of the window becomes filled, and ``over`` keeps the largest
    ``err / 2`` seen at each texel.
    """
    hc, wc, nk = canvas.shape
    p = take.shape[0]
    for r in range(p):
        y = (y0 + r) % hc
        for c in range(p):
            x = (x0 + c) % wc
            if take[r, c]:
                for k in range(nk):
                    canvas[y, x, k] = feats[qy + r, qx + c, k]
                smap[y, x, 0] = qy + r
                smap[y, x, 1] = qx + c
            filled[y, x] = True
            half = 0.5 * err[r, c]
            if half > over[y, x]:
                over[y, x] = half
