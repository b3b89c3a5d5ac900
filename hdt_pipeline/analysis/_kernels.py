"""Numba kernels of the importance analysis (private: the wrappers validate and allocate).

Conventions shared by every kernel
----------------------------------
``X`` is a condition-major texel matrix ``(n_conditions, T)`` float32, ``T`` =
texels x channels of one condition (or of one block of texels), or uint16
holding the bits of float16 texels (a float16 store read as it is,
:func:`hdt_pipeline.halfbits.kernel_view`): every read goes through
:func:`~hdt_pipeline.halfbits.as_float32`, exact, so both give the same sums. Supports of
interpolation are CSR triplets ``indptr (n+1,) int64, nbr (nnz,) int64,
w (nnz,) float32``: condition ``c`` is interpolated as
``sum_j w[j] * X[nbr[j]]`` for ``j in indptr[c]:indptr[c+1]``; an empty support
means "not interpolated" (its residual is left untouched).

Direction tables (see :mod:`.interpolation`) are ``cand (m, 4, m) int64`` and
``cdist (m, 4, m) float64``: for direction ``a`` and sector ``s`` the other
directions in that sector sorted by polar-plane distance, padded with -1 / inf.
``cond_index (n_views, n_lights) int64`` maps a (view, light) pair to its
condition, -1 where the set has no such condition.

Every sum is accumulated in float64 in an order fixed by the data alone
(``prange`` only over independent outputs), so results are byte-identical at any
thread count.

Integer constants and loop indices reach other kernels as ``np.int64``: numba
compiles a callee once per argument type, and a literal (``0``, a counter's
first value during type inference) or a ``prange`` index (``uint64`` in the
parallel loop's body, ``int64`` before) is a type of its own, each costing a
whole compilation on the first run.
"""

from __future__ import annotations

import numpy as np

from ..halfbits import as_float32
from ..jit import njit, prange

#: Texel values of one condition handled per pass over all conditions (cache blocking).
SUB_BLOCK = 256
#: Relative tolerance under which two candidates of a sector are equally near.
TIE_RTOL = 1e-9


@njit(cache=True, fastmath={"reassoc", "contract"})
def _residual(X, c, nbr, w, start, stop, s, e, tmp):
    """(sum |d|, sum d^2) of ``d = sum_j w[j] X[nbr[j], s:e] - X[c, s:e]`` (float64).

    Each row is taken as a contiguous slice: indexing ``X[row, s + t]`` instead
    kept LLVM from vectorising the loops (a scalar load per value, 3x slower).
    """
    m = e - s
    xc = X[c, s:e]
    for t in range(m):
        tmp[t] = -as_float32(xc[t])
    for j in range(start, stop):
        wj = w[j]
        xr = X[nbr[j], s:e]
        for t in range(m):
            tmp[t] += wj * as_float32(xr[t])
    acc_a = 0.0
    acc_q = 0.0
    for t in range(m):
        d = np.float64(tmp[t])
        acc_a += abs(d)
        acc_q += d * d
    return acc_a, acc_q


@njit(cache=True)
def _residual_row(X, c, nbr, w, start, stop, tmp):
    """(sum |d|, sum d^2) over the whole row of condition ``c``, sub-block by sub-block."""
    T = X.shape[1]
    total_a = 0.0
    total_q = 0.0
    for s in range(0, T, SUB_BLOCK):
        ra, rq = _residual(X, c, nbr, w, start, stop, s, min(T, s + SUB_BLOCK), tmp)
        total_a += ra
        total_q += rq
    return total_a, total_q


@njit(cache=True, fastmath={"reassoc", "contract"})
def _energy(X, c):
    """sum X[c]^2 in float64."""
    acc = 0.0
    for t in range(X.shape[1]):
        v = np.float64(as_float32(X[c, t]))
        acc += v * v
    return acc


@njit(cache=True, parallel=True, nogil=True)
def residual_sums(X, indptr, nbr, w, sad, sq, energy):
    """Add each condition's interpolation residual over the texels of ``X``.

    Parameters
    ----------
    X : (n, T) float32 or float16 bits, one block of texels under every condition
    indptr, nbr, w : CSR support of each condition (empty = skipped)
    sad, sq, energy : (n,) float64, accumulated in place: sum |d|, sum d^2 and
        sum x^2 (the last for every condition, supported or not)
    """
    n = X.shape[0]
    for q in prange(n):
        c = np.int64(q)
        energy[c] += _energy(X, c)
        a = indptr[c]
        b = indptr[c + 1]
        if a == b:
            continue
        tmp = np.empty(SUB_BLOCK, np.float32)
        ra, rq = _residual_row(X, c, nbr, w, a, b, tmp)
        sad[c] += ra
        sq[c] += rq


@njit(cache=True, parallel=True, nogil=True)
def box_filter(src, factor, out):
    """Mean of each ``factor x factor`` box: src (n, h, w, C) float32 or float16 bits ->
    out (n, h/f, w/f, C) float32.

    Sums in float64 in a fixed order; conditions are independent outputs.
    """
    n, ho, wo, nc = out.shape
    scale = 1.0 / (factor * factor)
    for c in prange(n):
        for y in range(ho):
            for x in range(wo):
                for k in range(nc):
                    acc = 0.0
                    for dy in range(factor):
                        for dx in range(factor):
                            acc += as_float32(src[c, y * factor + dy, x * factor + dx, k])
                    out[c, y, x, k] = np.float32(acc * scale)


@njit(cache=True)
def product_dist2(vi, li, pv, pl, a, b):
    """Squared distance of conditions a and b: view plane plus light plane (float64)."""
    dv0 = pv[vi[a], 0] - pv[vi[b], 0]
    dv1 = pv[vi[a], 1] - pv[vi[b], 1]
    dl0 = pl[li[a], 0] - pl[li[b], 0]
    dl1 = pl[li[a], 1] - pl[li[b], 1]
    return dv0 * dv0 + dv1 * dv1 + dl0 * dl0 + dl1 * dl1


@njit(cache=True)
def _side_pick(cand, cdist, a, lookup, alive, out_idx, out_d, k):
    """Append the nearest available direction of each sector of direction ``a``.

    ``lookup[b]`` is the condition using direction ``b`` (the other direction
    fixed), -1 if none; available = ``lookup[b] >= 0 and alive[lookup[b]]``.
    All candidates tied with a sector's nearest (relative ``TIE_RTOL``) are taken.
    Returns the new count ``k`` of ``out_idx`` (conditions) / ``out_d`` (distances).
    """
    m = cand.shape[2]
    for s in range(4):
        j0 = -1
        for j in range(m):
            b = cand[a, s, j]
            if b < 0:
                break
            ci = lookup[b]
            if ci >= 0 and alive[ci]:
                j0 = j
                break
        if j0 < 0:
            continue
        limit = cdist[a, s, j0] * (1.0 + TIE_RTOL)
        for j in range(j0, m):
            b = cand[a, s, j]
            if b < 0 or cdist[a, s, j] > limit:
                break
            ci = lookup[b]
            if ci >= 0 and alive[ci]:
                out_idx[k] = ci
                out_d[k] = cdist[a, s, j]
                k += 1
    return k


@njit(cache=True)
def condition_support(
    c, vi, li, cond_index, vcand, vdist, lcand, ldist, pv, pl, gain, alive, out_idx, out_w, out_d
):
    """Interpolation support of condition ``c`` from the alive conditions.

    Light side: conditions (v, l') for l' the sector neighbours of l among the
    alive lights of view v; view side: (v', l) likewise. Weights are inverse
    polar-plane distances normalised to sum 1. With no neighbour on either side
    the support is the nearest alive condition (product distance on the two
    polar planes, lowest index on ties) with weight 1.

    Returns
    -------
    (k, fallback) : entries written to ``out_idx`` / ``out_w``; True if the
    nearest-condition fallback was used. ``k = 0`` only when nothing else is alive.
    """
    v = vi[c]
    l = li[c]
    k = _side_pick(lcand, ldist, l, cond_index[v, :], alive, out_idx, out_d, 0)
    k = _side_pick(vcand, vdist, v, cond_index[:, l], alive, out_idx, out_d, k)
    if k > 0:
        total = 0.0
        for j in range(k):
            total += 1.0 / out_d[j]
        for j in range(k):
            out_w[j] = np.float32((1.0 / out_d[j]) / total * gain[out_idx[j]] / gain[c])
        return k, False
    best = -1
    best_d = np.inf
    for j in range(alive.shape[0]):
        if j == c or not alive[j]:
            continue
        d = product_dist2(vi, li, pv, pl, j, c)
        if d < best_d:
            best_d = d
            best = j
    if best < 0:
        return 0, True
    out_idx[0] = best
    out_w[0] = np.float32(gain[best] / gain[c])
    return 1, True


@njit(cache=True)
def fill_supports(targets, count, rows, nbargs, alive, idx, wts, cnt, fb, dist):
    """Support of ``targets[i]`` into row ``rows[i]`` of idx / wts / cnt / fb, i < count.

    ``nbargs`` is the grid's tuple ``(vi, li, cond_index, vcand, vdist, lcand,
    ldist, pv, pl, gain)`` (:meth:`.interpolation.Neighbourhood.kernel_args`).
    """
    vi, li, cond_index, vcand, vdist, lcand, ldist, pv, pl, gain = nbargs
    for i in range(count):
        r = rows[i]
        k, f = condition_support(
            targets[i],
            vi,
            li,
            cond_index,
            vcand,
            vdist,
            lcand,
            ldist,
            pv,
            pl,
            gain,
            alive,
            idx[r],
            wts[r],
            dist,
        )
        cnt[r] = k
        fb[r] = f


@njit(cache=True)
def supports_padded(targets, vi, li, cond_index, vcand, vdist, lcand, ldist, pv, pl, gain, alive):
    """Supports of several conditions: (len, S) padded index / weight, counts, fallback flags."""
    width = vcand.shape[0] + lcand.shape[0]
    nt = targets.shape[0]
    idx = np.full((nt, width), -1, np.int64)
    wts = np.zeros((nt, width), np.float32)
    cnt = np.zeros(nt, np.int64)
    fb = np.zeros(nt, np.bool_)
    dist = np.empty(width, np.float64)
    nbargs = (vi, li, cond_index, vcand, vdist, lcand, ldist, pv, pl, gain)
    fill_supports(targets, nt, np.arange(nt), nbargs, alive, idx, wts, cnt, fb, dist)
    return idx, wts, cnt, fb


@njit(cache=True)
def _refresh_errors(X, affected, n_aff, sup, supw, cnt, err, tmp):
    """Mean absolute residual of the affected conditions."""
    T = X.shape[1]
    for i in range(n_aff):
        c = affected[i]
        ra, _ = _residual_row(X, c, sup[c], supw[c], np.int64(0), cnt[c], tmp)
        err[c] = ra / T


@njit(cache=True, nogil=True)
def greedy_order(X, err0, vi, li, cond_index, vcand, vdist, lcand, ldist, pv, pl, gain):
    """Greedy removal: repeatedly drop the alive condition best reproduced by the others.

    The condition dropped is the alive one with the smallest mean absolute
    residual from its alive neighbours (lowest index on ties).

    After each drop only the conditions whose support held the dropped one
    (its row and column neighbours, and any nearest-condition fallback users)
    get a new support and error.

    Parameters
    ----------
    X : (n, T) float32 or float16 bits, every condition's texels (at the ranking resolution)
    err0 : (n,) float64, initial mean absolute residuals from all other conditions

    Returns
    -------
    order : (n,) int64, drop order; the last entry is the final survivor
    drop_error : (n,) float64, mean absolute residual of each condition when it
        was dropped (inf for the survivor)
    """
    n = X.shape[0]
    width = vcand.shape[0] + lcand.shape[0]
    alive = np.ones(n, np.bool_)
    everyone = np.arange(n)
    sup, supw, cnt, fb = supports_padded(
        everyone, vi, li, cond_index, vcand, vdist, lcand, ldist, pv, pl, gain, alive
    )
    err = err0.copy()
    order = np.empty(n, np.int64)
    drop_error = np.full(n, np.inf)
    affected = np.empty(n, np.int64)
    dist = np.empty(width, np.float64)
    tmp = np.empty(SUB_BLOCK, np.float32)
    nv, nl = cond_index.shape
    nbargs = (vi, li, cond_index, vcand, vdist, lcand, ldist, pv, pl, gain)
    for step in range(n - 1):
        best = -1
        best_e = np.inf
        for c in range(n):
            if alive[c] and (best < 0 or err[c] < best_e):
                best = c
                best_e = err[c]
        order[step] = best
        drop_error[best] = best_e
        alive[best] = False
        n_aff = np.int64(0)
        v = vi[best]
        l = li[best]
        for k in range(nl + nv):
            c2 = cond_index[v, k] if k < nl else cond_index[k - nl, l]
            if c2 < 0 or not alive[c2] or fb[c2]:
                continue
            for j in range(cnt[c2]):
                if sup[c2, j] == best:
                    affected[n_aff] = c2
                    n_aff += 1
                    break
        for c2 in range(n):
            if alive[c2] and fb[c2] and sup[c2, 0] == best:
                affected[n_aff] = c2
                n_aff += 1
        fill_supports(affected, n_aff, affected, nbargs, alive, sup, supw, cnt, fb, dist)
        _refresh_errors(X, affected, n_aff, sup, supw, cnt, err, tmp)
    for c in range(n):
        if alive[c]:
            order[n - 1] = c
    return order, drop_error


@njit(cache=True)
def farthest_point_order(vi, li, pv, pl, first):
    """Farthest-point order of the conditions in the product polar-plane metric.

    Starts at ``first``; each next condition is the one farthest from all chosen
    so far (lowest index on ties). Returns (n,) int64.
    """
    n = vi.shape[0]
    dmin = np.full(n, np.inf)
    chosen = np.zeros(n, np.bool_)
    order = np.empty(n, np.int64)
    cur = first
    for k in range(n):
        order[k] = cur
        chosen[cur] = True
        nxt = -1
        far = -1.0
        for j in range(n):
            if chosen[j]:
                continue
            d = product_dist2(vi, li, pv, pl, j, cur)
            if d < dmin[j]:
                dmin[j] = d
            if dmin[j] > far:
                far = dmin[j]
                nxt = j
        cur = nxt
    return order


@njit(cache=True, fastmath={"reassoc"})
def _sad_row(V, a, out):
    T, D = V.shape
    for b in range(a + 1, T):
        acc = 0.0
        for d in range(D):
            acc += abs(np.float64(V[a, d]) - np.float64(V[b, d]))
        out[a, b] = np.float32(acc)
        out[b, a] = np.float32(acc)


@njit(cache=True, parallel=True)
def sad_table(V):
    """Exact pairwise SAD of texel vectors: V (T, D) float32 -> (T, T) float32.

    ``out[a, b] = sum_d |V[a, d] - V[b, d]|`` accumulated in float64; symmetric,
    zero diagonal. Each parallel iteration fills rows ``i`` and ``T - 1 - i`` (the
    upper triangle of each, balanced work), so every entry has one writer.
    """
    T = V.shape[0]
    out = np.zeros((T, T), np.float32)
    for i in prange((T + 1) // 2):
        _sad_row(V, i, out)
        if T - 1 - i != i:
            _sad_row(V, T - 1 - i, out)
    return out
