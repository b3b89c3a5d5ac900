"""Numba kernel of the kept-set refinement by exchanges (private: see :mod:`.refine`).

State shared by the helpers below, over all ``n`` conditions:

``alive``  (n,) bool, the kept set
``sup, supw, cnt, fb``  padded interpolation supports (as
    :func:`._kernels.supports_padded`) of every dropped condition from the
    kept ones; rows of kept conditions are unused
``err``    (n,) float64, each dropped condition's sum of squared residuals
    against its support over the texels of ``X``; 0 for kept conditions

passed around as ``state = (alive, sup, supw, cnt, fb, err)``, with the grid as
``nbargs = (vi, li, cond_index, vcand, vdist, lcand, ldist, pv, pl, gain)`` (see
:mod:`._kernels`) and ``secs = (vsec, lsec)`` (:func:`sector_of` of the view
and light tables). ``work = (out, saved, dist, tmp)`` is scratch space: a
condition list, :func:`_saved` room, and the buffers of the support search and
the residual.

Every loop runs in an order fixed by the data alone, so the result does not
depend on the thread count.

No kernel here takes a flag, and integer constants reach other kernels as
``np.int64(...)``: numba compiles a callee once per literal value it is passed
(and once for a variable's first literal value during type inference), so a
literal argument costs a whole compilation of the callee on the first run.
"""

from __future__ import annotations

import numpy as np

from ..jit import njit
from ._kernels import SUB_BLOCK, _residual_row, fill_supports, product_dist2, supports_padded

#: A swap is taken only if it lowers the total by more than this fraction.
MIN_GAIN = 1e-9
#: Relative slack of the test whether a joining condition can enter a support
#: (looser than the neighbour search's tie tolerance: it may only over-include).
JOIN_SLACK = 1e-6


@njit(cache=True)
def _has(sup, cnt, c, a):
    for j in range(cnt[c]):
        if sup[c, j] == a:
            return True
    return False


@njit(cache=True)
def sector_of(cand):
    """Sector of direction b around a, -1 if b == a: (m, 4, m) sector table -> (m, m) int8."""
    m = cand.shape[0]
    out = np.full((m, m), -1, np.int8)
    for a in range(m):
        for s in range(4):
            for j in range(cand.shape[2]):
                b = cand[a, s, j]
                if b < 0:
                    break
                out[a, b] = s
    return out


@njit(cache=True)
def _can_enter(c, b, own, other, pos, sector, sup, cnt):
    """Whether ``b``, joining, can enter the support of dropped ``c`` in its row or column.

    ``own``/``other`` are the direction indices (view or light) of the plane
    where c and b differ and of the one they share; ``pos`` that plane's
    polar-plane points, ``sector`` its :func:`sector_of` table. True when c
    has no neighbour in b's sector on that plane, or b is about as near as it.
    """
    s = sector[own[c], own[b]]
    db = np.hypot(pos[own[b], 0] - pos[own[c], 0], pos[own[b], 1] - pos[own[c], 1])
    for j in range(cnt[c]):
        e = sup[c, j]
        if other[e] != other[c] or sector[own[c], own[e]] != s:
            continue
        de = np.hypot(pos[own[e], 0] - pos[own[c], 0], pos[own[e], 1] - pos[own[c], 1])
        return db <= de * (1.0 + JOIN_SLACK)
    return True


@njit(cache=True)
def _users(a, nbargs, secs, state, out):
    """Dropped conditions whose support may change now that ``a`` has left or joined the kept set.

    ``a`` has joined if ``alive[a]``, else left.
    Leaving: those whose support holds ``a``. Joining: the dropped conditions
    of ``a``'s view row and light column it can enter (:func:`_can_enter`; all
    fallback users among them), and every other fallback user at least as near
    to ``a`` as to its current source. Written to ``out``; returns the count.
    """
    vi, li, cond_index, _, _, _, _, pv, pl, _ = nbargs
    vsec, lsec = secs
    alive, sup, _, cnt, fb, _ = state
    adding = alive[a]
    nv, nl = cond_index.shape
    m = 0
    v = vi[a]
    l = li[a]
    for k in range(nl + nv):
        c = cond_index[v, k] if k < nl else cond_index[k - nl, l]
        if c < 0 or c == a or alive[c] or (fb[c] and not adding):
            continue
        if adding:
            row = k < nl  # same view: a differs from c in the light
            take = fb[c] or (
                _can_enter(c, a, li, vi, pl, lsec, sup, cnt)
                if row
                else _can_enter(c, a, vi, li, pv, vsec, sup, cnt)
            )
        else:
            take = _has(sup, cnt, c, a)
        if take:
            out[m] = c
            m += 1
    for c in range(alive.shape[0]):
        if alive[c] or not fb[c] or c == a:
            continue
        if adding:
            if vi[c] == v or li[c] == l:
                continue  # taken above
            if cnt[c] == 0 or product_dist2(vi, li, pv, pl, c, a) <= product_dist2(
                vi, li, pv, pl, c, sup[c, 0]
            ):
                out[m] = c
                m += 1
        elif cnt[c] > 0 and sup[c, 0] == a:
            out[m] = c
            m += 1
    return m


@njit(cache=True)
def _copy_row(dst, i, src, j):
    """``dst[i] = src[j]`` for 2-d arrays, element by element.

    (A row assignment would compile numba's shape-mismatch error formatting
    into every kernel that makes one, seconds of the first run.)
    """
    for t in range(dst.shape[1]):
        dst[i, t] = src[j, t]


@njit(cache=True)
def _sq_error(X, c, sup, supw, cnt, tmp):
    if cnt[c] == 0:
        return 0.0
    _, rq = _residual_row(X, c, sup[c], supw[c], np.int64(0), cnt[c], tmp)
    return rq


@njit(cache=True)
def _update(X, targets, m, force, nbargs, state, saved, dist, tmp):
    """New supports and errors of ``targets[:m]``; their old state is saved first.

    A target's error is recomputed when its support changed, and always for
    ``targets[:force]`` (rows that held no valid support). Returns the change
    of the total error.
    """
    alive, sup, supw, cnt, fb, err = state
    s_sup, s_w, s_cnt, s_fb, s_err = saved
    delta = 0.0
    for i in range(m):
        c = targets[i]
        _copy_row(s_sup, i, sup, c)
        _copy_row(s_w, i, supw, c)
        s_cnt[i] = cnt[c]
        s_fb[i] = fb[c]
        s_err[i] = err[c]
    fill_supports(targets, m, targets, nbargs, alive, sup, supw, cnt, fb, dist)
    for i in range(m):
        c = targets[i]
        same = i >= force and cnt[c] == s_cnt[i]
        if same:
            for j in range(cnt[c]):
                if sup[c, j] != s_sup[i, j] or supw[c, j] != s_w[i, j]:
                    same = False
                    break
        if not same:
            err[c] = _sq_error(X, c, sup, supw, cnt, tmp)
        delta += err[c] - s_err[i]
    return delta


@njit(cache=True)
def _restore(targets, m, state, saved):
    """Put back the state :func:`_update` saved for ``targets[:m]``."""
    _, sup, supw, cnt, fb, err = state
    s_sup, s_w, s_cnt, s_fb, s_err = saved
    for i in range(m):
        c = targets[i]
        _copy_row(sup, c, s_sup, i)
        _copy_row(supw, c, s_w, i)
        cnt[c] = s_cnt[i]
        fb[c] = s_fb[i]
        err[c] = s_err[i]


@njit(cache=True)
def _saved(n, width):
    """Room to save the state of up to ``n`` conditions (see :func:`_update`)."""
    return (
        np.empty((n, width), np.int64),
        np.empty((n, width), np.float32),
        np.empty(n, np.int64),
        np.empty(n, np.bool_),
        np.empty(n, np.float64),
    )


@njit(cache=True)
def _worst(err, alive, k, out):
    """The ``k`` dropped conditions with the largest errors (lowest index on ties), -1 padded."""
    out[:] = -1
    for c in range(err.shape[0]):
        if alive[c]:
            continue
        e = err[c]
        j = k
        while j > 0 and (out[j - 1] < 0 or err[out[j - 1]] < e):
            j -= 1
        if j < k:
            for t in range(k - 1, j, -1):
                out[t] = out[t - 1]
            out[j] = c


@njit(cache=True)
def _join(X, b, nbargs, secs, state, work):
    """Let dropped ``b`` join: (change of the total, count of users updated, saved in ``work``)."""
    alive, _, _, _, _, err = state
    out, saved, dist, tmp = work
    alive[b] = True
    err_b = err[b]
    err[b] = 0.0
    m = _users(b, nbargs, secs, state, out)
    return _update(X, out, m, np.int64(0), nbargs, state, saved, dist, tmp) - err_b, m


@njit(cache=True)
def _join_delta(X, b, nbargs, secs, state, work):
    """Change of the total if dropped ``b`` joined the kept set; the state is left as it was."""
    alive, _, _, _, _, err = state
    err_b = err[b]
    delta, m = _join(X, b, nbargs, secs, state, work)
    _restore(work[0], m, state, work[1])
    err[b] = err_b
    alive[b] = False
    return delta


@njit(cache=True)
def exchange(
    X, kept, sweeps, candidates, vi, li, cond_index, vcand, vdist, lcand, ldist, pv, pl, gain
):
    """Refine a kept set by swaps that lower the total squared residual of the dropped ones.

    In each sweep, for every condition ``a`` kept at the sweep's start (ascending):
    drop ``a``, take in the dropped condition ``b`` the kept set now reproduces
    worst (largest squared residual, lowest index on ties), and keep the swap
    only if the total over all dropped conditions falls by more than
    :data:`MIN_GAIN` of itself; otherwise undo it. Stops after ``sweeps``
    sweeps or the first sweep without a swap.

    Parameters
    ----------
    X : (n, T) float32, every condition's texels (a low resolution is enough)
    kept : (k,) int64, the starting kept set, 1 <= k < n

    Returns
    -------
    kept : (k,) int64 ascending, the refined set
    total : (sweeps + 1,) float64, total squared residual before and after each
        sweep (trailing entries repeat the last when it stopped early)
    swaps : int, swaps taken
    """
    n = X.shape[0]
    nbargs = (vi, li, cond_index, vcand, vdist, lcand, ldist, pv, pl, gain)
    secs = (sector_of(vcand), sector_of(lcand))
    alive = np.zeros(n, np.bool_)
    for i in range(kept.shape[0]):
        alive[kept[i]] = True
    everyone = np.arange(n)
    sup, supw, cnt, fb = supports_padded(
        everyone, vi, li, cond_index, vcand, vdist, lcand, ldist, pv, pl, gain, alive
    )
    tmp = np.empty(SUB_BLOCK, np.float32)
    err = np.zeros(n, np.float64)
    for c in range(n):
        if not alive[c]:
            err[c] = _sq_error(X, c, sup, supw, cnt, tmp)
    total = err.sum()
    width = sup.shape[1]
    dist = np.empty(width, np.float64)
    out_a = np.empty(n, np.int64)
    saved_a = _saved(n, width)
    state = (alive, sup, supw, cnt, fb, err)
    work_b = (np.empty(n, np.int64), _saved(n, width), dist, tmp)
    cand = np.empty(candidates, np.int64)
    history = np.empty(sweeps + 1, np.float64)
    history[0] = total
    swaps = 0
    done = 0
    for sweep in range(sweeps):
        order = np.flatnonzero(alive)
        moved = 0
        for a in order:
            # a leaves: it and the users of its support are interpolated anew
            alive[a] = False
            out_a[0] = a
            m_a = 1 + _users(a, nbargs, secs, state, out_a[1:])
            d_a = _update(X, out_a, m_a, np.int64(1), nbargs, state, saved_a, dist, tmp)
            _worst(err, alive, candidates, cand)
            best_b = np.int64(-1)
            best_total = total * (1.0 - MIN_GAIN)
            for i in range(candidates):
                b = cand[i]
                if b < 0 or b == a:
                    continue
                t_b = total + d_a + _join_delta(X, b, nbargs, secs, state, work_b)
                if t_b < best_total:
                    best_total = t_b
                    best_b = b
            if best_b >= 0:
                total += d_a + _join(X, best_b, nbargs, secs, state, work_b)[0]
                moved += 1
                continue
            _restore(out_a, m_a, state, saved_a)
            alive[a] = True
        swaps += moved
        done = sweep + 1
        history[done] = total
        if moved == 0:
            break
    for s in range(done + 1, sweeps + 1):
        history[s] = total
    return np.flatnonzero(alive).astype(np.int64), history, swaps
