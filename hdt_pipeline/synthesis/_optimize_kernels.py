"""Numeric kernels of texture optimization (numba, compiled once and cached on disk).

The search and the two votes (the mean, :func:`vote`, and the discrete
:func:`nearest_proposal`) are Jacobi steps: every output texel reads the previous
nearest-neighbour field and target and writes only its own entry, so the rows
run in parallel (``prange``) with byte-identical results at any thread count.
Random choices come from a counter-based hash of (seed, texel, step), never
from a shared generator. Plain-loop references live in
``tests/test_synthesis_optimize.py``.

A nearest-neighbour field ``nnf`` (Ho, Wo, 2) int32 holds, for each output
texel, the centre of its exemplar patch; centres keep ``radius`` away from the
exemplar border, so every texel of every patch lies inside the exemplar.
"""

from __future__ import annotations

import numpy as np

from ..jit import njit, prange

_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
#: The 4 neighbours propagation reads: up, down, left, right.
_STEP_Y = np.array([-1, 1, 0, 0], np.int64)
_STEP_X = np.array([0, 0, -1, 1], np.int64)


@njit(cache=True)
def _mix(z):
    """SplitMix64 finaliser: a uint64 -> a well-mixed uint64."""
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def hash_uniform(seed, a, b):
    """Deterministic uniform integer in [0, 2^31) from three non-negative ints."""
    z = _mix(np.uint64(seed) * _GOLDEN + np.uint64(a))
    z = _mix(z + np.uint64(b) * _GOLDEN)
    return np.int64(z >> np.uint64(33))


@njit(cache=True, inline="always")
def _out_index(v, n, wrap):
    """Output coordinate ``v`` wrapped into [0, n) when ``wrap``; -1 when outside."""
    if wrap:
        return v % n
    if v < 0 or v >= n:
        return -1
    return v


@njit(cache=True)
def patch_cost(target, tmap, feats, y, x, cy, cx, radius, wrap, bound):
    """Squared distance of the output patch at (y, x) to the exemplar patch at (cy, cx).

    The output texel q holds ``target[q]``, or, when ``tmap`` has rows,
    ``target[tmap[q]]`` (``target`` is then the exemplar's features, read through
    the source map ``tmap`` without forming the tile). Output offsets outside the
    tile (unless ``wrap``) are left out, the same ones for every candidate of a
    texel. Stops early once the sum passes ``bound`` (the caller's best so far)
    and returns it as it stands then.
    """
    mapped = tmap.shape[0] > 0
    ho = tmap.shape[0] if mapped else target.shape[0]
    wo = tmap.shape[1] if mapped else target.shape[1]
    nf = target.shape[2]
    d = 0.0
    for oy in range(-radius, radius + 1):
        qy = _out_index(y + oy, ho, wrap)
        if qy < 0:
            continue
        for ox in range(-radius, radius + 1):
            qx = _out_index(x + ox, wo, wrap)
            if qx < 0:
                continue
            ty, tx = qy, qx
            if mapped:
                ty, tx = tmap[qy, qx, 0], tmap[qy, qx, 1]
            for c in range(nf):
                diff = target[ty, tx, c] - feats[cy + oy, cx + ox, c]
                d += diff * diff
        if d >= bound:
            return d
    return d


@njit(cache=True)
def _proposals(nnf, y, x, radius, wrap, qy, qx, sy, sx):
    """The patches over output texel (y, x) and what they propose for it.

    Fills, in raster order of the window, ``qy, qx`` (the patches' output texels) and
    ``sy, sx`` (``nnf[q] + (p - q)``, the exemplar texel each proposes); returns how many
    (offsets outside the tile are left out unless ``wrap``).
    """
    ho, wo = nnf.shape[0], nnf.shape[1]
    n = 0
    for oy in range(-radius, radius + 1):
        ty = _out_index(y + oy, ho, wrap)
        if ty < 0:
            continue
        for ox in range(-radius, radius + 1):
            tx = _out_index(x + ox, wo, wrap)
            if tx < 0:
                continue
            qy[n] = ty
            qx[n] = tx
            sy[n] = nnf[ty, tx, 0] - oy
            sx[n] = nnf[ty, tx, 1] - ox
            n += 1
    return n


@njit(cache=True, parallel=True)
def vote(feats, nnf, weight, radius, wrap):
    """E-step: each output texel is the weighted mean of what the patches over it propose.

    The patch of output texel q proposes ``feats[nnf[q] + (p - q)]`` for texel
    p of its window, with the weight ``weight[q]`` (Kwatra et al.'s robust
    weights).

    Parameters
    ----------
    feats : (H, W, D) float32 exemplar features
    nnf : (Ho, Wo, 2) int32 patch centres, at least ``radius`` inside the exemplar
    weight : (Ho, Wo) float64 > 0
    radius : int >= 0, patch radius
    wrap : bool, toroidal output

    Returns
    -------
    (Ho, Wo, D) float32 target.
    """
    ho, wo = nnf.shape[0], nnf.shape[1]
    nf = feats.shape[2]
    side = 2 * radius + 1
    out = np.empty((ho, wo, nf), np.float32)
    for y in prange(ho):
        acc = np.empty(nf, np.float64)
        qy = np.empty(side * side, np.int64)
        qx = np.empty(side * side, np.int64)
        sy = np.empty(side * side, np.int64)
        sx = np.empty(side * side, np.int64)
        for x in range(wo):
            acc[:] = 0.0
            wsum = 0.0
            for i in range(_proposals(nnf, y, x, radius, wrap, qy, qx, sy, sx)):
                wq = weight[qy[i], qx[i]]
                for c in range(nf):
                    acc[c] += wq * feats[sy[i], sx[i], c]
                wsum += wq
            for c in range(nf):
                out[y, x, c] = acc[c] / wsum
    return out


@njit(cache=True, parallel=True)
def nearest_proposal(feats, nnf, smap, active, radius, wrap):
    """Discrete E-step: each active texel takes the proposal nearest their mean.

    The patches over texel p propose the exemplar texels ``nnf[q] + (p - q)``
    (as in :func:`vote`); p takes the one whose features are nearest (squared
    distance) the unweighted mean of all of them, so that it stays a texel of
    the exemplar (the first in raster order of the window keeps a tie).

    Parameters
    ----------
    feats : (H, W, D) float32 exemplar features
    nnf : (Ho, Wo, 2) int32 patch centres, at least ``radius`` inside the exemplar
    smap : (Ho, Wo, 2) int32, the source map the texels that are not active keep
    active : (Ho, Wo) bool
    radius : int >= 0, patch radius
    wrap : bool, toroidal output

    Returns
    -------
    (Ho, Wo, 2) int32, the new source map.
    """
    ho, wo = nnf.shape[0], nnf.shape[1]
    nf = feats.shape[2]
    side = 2 * radius + 1
    out = smap.copy()
    for y in prange(ho):
        qy = np.empty(side * side, np.int64)
        qx = np.empty(side * side, np.int64)
        py = np.empty(side * side, np.int64)
        px = np.empty(side * side, np.int64)
        sy = np.empty(side * side, np.int64)
        sx = np.empty(side * side, np.int64)
        count = np.empty(side * side, np.int64)
        mean = np.empty(nf, np.float64)
        for x in range(wo):
            if not active[y, x]:
                continue
            # the distinct proposals, in raster order: the windows inside one copy
            # propose the same texel one after another
            n = _proposals(nnf, y, x, radius, wrap, qy, qx, py, px)
            u = 0
            for k in range(n):
                if u > 0 and py[k] == sy[u - 1] and px[k] == sx[u - 1]:
                    count[u - 1] += 1
                    continue
                sy[u] = py[k]
                sx[u] = px[k]
                count[u] = 1
                u += 1
            mean[:] = 0.0
            for i in range(u):
                for c in range(nf):
                    mean[c] += count[i] * feats[sy[i], sx[i], c]
            for c in range(nf):
                mean[c] /= n
            best = np.inf
            pick = 0
            for i in range(u):
                d = 0.0
                for c in range(nf):
                    diff = feats[sy[i], sx[i], c] - mean[c]
                    d += diff * diff
                if d < best:
                    best = d
                    pick = i
            out[y, x, 0] = sy[pick]
            out[y, x, 1] = sx[pick]
    return out


@njit(cache=True)
def _clamp(v, lo, hi):
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


@njit(cache=True)
def _extra(penalty, nearby, spread, cy, cx, gy, gx, own):
    """Uniformity penalty plus ``spread`` per other nearby use of centre (cy, cx)."""
    uses = nearby[gy, gx, cy, cx] - (1.0 if own else 0.0)
    return penalty[cy, cx] + spread * uses


@njit(cache=True)
def _try(cand, cy, cx, gy, gx, y, x, best, by, bx):
    """One candidate centre (cy, cx) of texel (y, x) against the best so far.

    ``cand`` = (target, tmap, feats, penalty, nearby, spread, radius, wrap, oy, ox):
    what :func:`search` compares with, (oy, ox) the texel's centre in the input
    field. Returns the new (best, by, bx); the earlier candidate keeps a tie.
    """
    target, tmap, feats, penalty, nearby, spread, radius, wrap, oy, ox = cand
    if cy == by and cx == bx:
        return best, by, bx
    pen = _extra(penalty, nearby, spread, cy, cx, gy, gx, cy == oy and cx == ox)
    if pen >= best:
        return best, by, bx
    d = pen + patch_cost(target, tmap, feats, y, x, cy, cx, radius, wrap, best - pen)
    if d < best:
        return d, cy, cx
    return best, by, bx


@njit(cache=True, parallel=True)
def search(
    target, tmap, feats, nnf, penalty, nearby, cell, spread, radius, wrap, seed, samples, active
):
    """M-step: for each output texel, the exemplar patch nearest its target patch.

    Candidates (PatchMatch): the texel's current centre; the centres of its 4
    neighbours shifted back by their offset (propagation); then
    ``samples`` random centres around the best so far, in a window halving from
    the exemplar's size down to 1 texel. Each costs :func:`patch_cost` plus
    ``penalty`` at its centre (spatial uniformity) plus ``spread`` for each
    other output texel near this one that already uses that centre
    (``nearby``; a repeat an eye would see); ties keep the earlier candidate.
    Jacobi: every texel reads the input field only. A texel that is not
    ``active`` keeps its centre (and its cost is not computed: 0).

    Parameters
    ----------
    target : (Ho, Wo, D) float32, the voted target; or, with ``tmap``, the exemplar's
        (H, W, D) features the target is read from
    tmap : (Ho, Wo, 2) int32 source map (the target is ``target[tmap]``), or an empty
        (0, 0, 2) array (the target is ``target`` itself)
    feats : (H, W, D) float32
    nnf : (Ho, Wo, 2) int32, centres in [radius, H - 1 - radius] x [radius, W - 1 - radius]
    penalty : (H, W) float64 >= 0, added to a candidate's cost at its centre
    nearby : (Cy, Cx, H, W) float32, per cell of ``cell x cell`` output texels, how
        many texels of the cell and its 8 neighbour cells use each centre (the
        input field's)
    cell : int >= 1
    spread : float >= 0, cost of each such use by another texel
    radius : int >= 0
    wrap : bool
    seed : int >= 0, keys the random candidates (with the texel)
    samples : int >= 0, random candidates per texel
    active : (Ho, Wo) bool, the texels searched

    Returns
    -------
    nnf : (Ho, Wo, 2) int32, the new centres
    cost : (Ho, Wo) float64, their costs
    """
    ho, wo = nnf.shape[0], nnf.shape[1]
    h, w = feats.shape[0], feats.shape[1]
    lo_y, hi_y = radius, h - 1 - radius
    lo_x, hi_x = radius, w - 1 - radius
    out = np.empty_like(nnf)
    cost = np.empty((ho, wo), np.float64)
    for y in prange(ho):
        for x in range(wo):
            by = nnf[y, x, 0]
            bx = nnf[y, x, 1]
            if not active[y, x]:
                out[y, x, 0] = by
                out[y, x, 1] = bx
                cost[y, x] = 0.0
                continue
            gy, gx = y // cell, x // cell
            cand = (target, tmap, feats, penalty, nearby, spread, radius, wrap, by, bx)
            best = _extra(penalty, nearby, spread, by, bx, gy, gx, True)
            best += patch_cost(target, tmap, feats, y, x, by, bx, radius, wrap, np.inf)
            for j in range(4):
                dy = _STEP_Y[j]
                dx = _STEP_X[j]
                qy = _out_index(y + dy, ho, wrap)
                qx = _out_index(x + dx, wo, wrap)
                if qy < 0 or qx < 0:
                    continue
                cy = nnf[qy, qx, 0] - dy
                cx = nnf[qy, qx, 1] - dx
                if cy < lo_y or cy > hi_y or cx < lo_x or cx > hi_x:
                    continue
                best, by, bx = _try(cand, cy, cx, gy, gx, y, x, best, by, bx)
            span = max(h, w)
            for s in range(samples):
                r = hash_uniform(seed, y * wo + x, s)
                ry = r % (2 * span + 1) - span
                rx = (r // (2 * span + 1)) % (2 * span + 1) - span
                cy = _clamp(by + ry, lo_y, hi_y)
                cx = _clamp(bx + rx, lo_x, hi_x)
                span = max(1, span // 2)
                best, by, bx = _try(cand, cy, cx, gy, gx, y, x, best, by, bx)
            out[y, x, 0] = by
            out[y, x, 1] = bx
            cost[y, x] = best
    return out, cost


@njit(cache=True, parallel=True)
def remap(values, xp, fp):
    """Piecewise-linear map of each channel through its own table (``numpy.interp`` per column).

    Parameters
    ----------
    values : (n, D) float32
    xp : (Q, D) float64, non-decreasing in each column (Q >= 2)
    fp : (Q, D) float64

    Returns
    -------
    (n, D) float32; values below ``xp[0]`` map to ``fp[0]``, above ``xp[-1]`` to ``fp[-1]``.
    """
    n, d = values.shape
    q = xp.shape[0]
    out = np.empty((n, d), np.float32)
    for i in prange(n):
        for c in range(d):
            v = values[i, c]
            if v <= xp[0, c]:
                out[i, c] = fp[0, c]
                continue
            if v >= xp[q - 1, c]:
                out[i, c] = fp[q - 1, c]
                continue
            lo, hi = 0, q - 1
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if xp[mid, c] <= v:
                    lo = mid
                else:
                    hi = mid
            span = xp[hi, c] - xp[lo, c]
            t = (v - xp[lo, c]) / span if span > 0 else 0.0
            out[i, c] = fp[lo, c] + t * (fp[hi, c] - fp[lo, c])
    return out
