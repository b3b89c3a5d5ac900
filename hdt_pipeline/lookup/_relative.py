"""Numba kernels of ``cubic``'s relative-azimuth rule (:mod:`.rings`): the view taps of
each light tap are taken at the view's azimuth turned with that light tap.

A query (view, light) gets its 16 light taps ``j`` (:func:`._kernels.ring_taps`),
each with its ``turn_j`` (the query light's azimuth minus the tap's). For light tap
``j`` the view is turned by ``-turn_j`` about the normal and gets its own 16 view
taps there; condition ``(view tap, light tap j)`` has weight ``w_view * w_j``. The
view's theta weights do not depend on the turn (computed once a query,
:func:`view_rings`); its phi taps do, so they are computed in the kernels, never
stored (256 condition taps a light would be 4 KiB a sample).

Determinism: every kernel writes one output row per query (``used_rows`` one mark
row per block, or-ed in block order) and never reduces across queries.
"""

from __future__ import annotations

import numpy as np

from ..jit import njit, prange
from ._kernels import (
    SHADE_BLOCK,
    SNAP_ANGLE,
    USED_BLOCK,
    _angles,
    _lit,
    _theta_taps,
    _wrap,
    _wrap_phase,
    any_row,
    bilinear_bases,
    bilinear_texels,
    catmull_rom,
    flat_texels,
    phi_knots,
    sum_four,
)

#: Condition taps of one query light: 16 light taps x 16 view taps.
PAIRS = 256


@njit(cache=True, parallel=True)
def view_rings(vectors, ring_theta, first):
    """The theta part of the view taps: (m,) int64 ring ``i`` (slots are rings
    ``i - 1 .. i + 2``), (m, 4) float64 their weights, (m,) float64 the view's phi."""
    m = vectors.shape[0]
    ring = np.zeros(m, np.int64)
    tw = np.zeros((m, 4))
    phi = np.zeros(m)
    for q in prange(m):
        theta, phi[q] = _angles(vectors[q, 0], vectors[q, 1], vectors[q, 2])
        i, w = _theta_taps(theta, ring_theta, first)
        ring[q] = i
        tw[q, 0], tw[q, 1], tw[q, 2], tw[q, 3] = w
    return ring, tw, phi


@njit(cache=True)
def pairs(ring, tw, phi, l_idx, l_w, l_turn, views, ring_rows, pair_row, pair_w):
    """The condition taps of one query light into ``pair_row`` / ``pair_w``; returns their count.

    ring, tw (4,), phi : the view's :func:`view_rings`; l_idx, l_w, l_turn : (16,) its
    light taps, weights and the turns to apply; views : the view ring set's
    (ring_shift, ring_start, ring_count, phis); ring_rows : (n_lights, N) int64 the
    row of the pair (view at position ``i`` of the rings' layout, light). Taps of
    weight 0 are left out.
    """
    ring_shift, ring_start, ring_count, phis = views
    n_rings = ring_start.shape[0]
    n = 0
    for j in range(l_idx.shape[0]):
        wl = l_w[j]
        if wl == 0.0:
            continue
        rows = ring_rows[l_idx[j]]
        for slot in range(4):
            r = ring - 1 + slot
            if tw[slot] == 0.0 or r < 0 or r >= n_rings:
                continue
            wv = tw[slot] * wl
            start, count = ring_start[r], ring_count[r]
            if count == 1:
                pair_row[n] = rows[start]
                pair_w[n] = wv
                n += 1
                continue
            phase = _wrap_phase(phi - l_turn[j] + ring_shift[r])
            at, k = phi_knots(phis, start, count, phase)
            cw = catmull_rom(k[0], k[1], k[2], k[3], True, True, phase)
            for c in range(4):
                if cw[c] != 0.0:
                    pair_row[n] = rows[at[c]]
                    pair_w[n] = wv * cw[c]
                    n += 1
    return n


@njit(cache=True, parallel=True)
def condition_taps(ring, tw, phi, l_idx, l_w, l_turn, views, ring_rows):
    """All condition taps: (m, L, PAIRS) int64 rows (of ``ring_rows``) and float64
    weights (unused: row 0, weight 0). View parts (m,), (m, 4), (m,); light parts
    (m, L, 16); the rest as :func:`pairs`."""
    m, n_lights = l_idx.shape[0], l_idx.shape[1]
    idx = np.zeros((m, n_lights, PAIRS), np.int64)
    w = np.zeros((m, n_lights, PAIRS))
    for q in prange(m):
        for li in range(n_lights):
            pairs(
                ring[q],
                tw[q],
                phi[q],
                l_idx[q, li],
                l_w[q, li],
                l_turn[q, li],
                views,
                ring_rows,
                idx[q, li],
                w[q, li],
            )
    return idx, w


#: Length of a :func:`_row_key`: 4 view slots, 16 light taps, 16 x 4 phi brackets.
KEY = 4 + 16 + 64


@njit(cache=True)
def _row_key(ring, tw, phi, l_idx, l_turn, lit, views, held, key):
    """What decides the rows :func:`pairs` gives (not their weights), into ``key`` (KEY,)
    int64: the view's rings (-1 unused), the light taps (-1: weight 0, ``lit[j]``
    False) and per (light tap, view ring) the phi bracket: ``3 * position of its
    second sample + s``, s = 1 / 2 when the turned phase is on that sample / the next
    (Catmull-Rom snaps: that one tap), 0 otherwise (all four); -1 unused, 0 the pole,
    -3 when every row of that light tap and view ring is held already (``held`` of
    :func:`_held_rings`: not located, nothing to mark)."""
    ring_shift, ring_start, ring_count, phis = views
    n_rings = ring_start.shape[0]
    for slot in range(4):
        r = ring - 1 + slot
        key[slot] = r if tw[slot] != 0.0 and r >= 0 and r < n_rings else -1
    for j in range(16):
        key[4 + j] = l_idx[j] if lit[j] else -1
        for slot in range(4):
            e = 20 + 4 * j + slot
            r = key[slot]
            if key[4 + j] < 0 or r < 0:
                key[e] = -1
            elif held[key[4 + j], r]:
                key[e] = -3
            elif ring_count[r] == 1:
                key[e] = 0
            else:
                phase = _wrap_phase(phi - l_turn[j] + ring_shift[r])
                at, k = phi_knots(phis, ring_start[r], ring_count[r], phase)
                snap = 1 if phase - k[1] <= SNAP_ANGLE else (2 if k[2] - phase <= SNAP_ANGLE else 0)
                key[e] = 3 * at[1] + snap


@njit(cache=True)
def _mark_key(key, views, ring_rows, marks):
    """Set ``marks[row]`` for every row of a :func:`_row_key`."""
    _, ring_start, ring_count, _ = views
    for j in range(16):
        if key[4 + j] < 0:
            continue
        rows = ring_rows[key[4 + j]]
        for slot in range(4):
            e = key[20 + 4 * j + slot]
            if e < 0:
                continue
            r = key[slot]
            start, count = ring_start[r], ring_count[r]
            if count == 1:
                marks[rows[start]] = True
                continue
            second, snap = e // 3, e % 3
            for c in range(4):
                if snap == 0 or snap == c:
                    pos, _ = _wrap(second - start - 1 + c, count)
                    marks[rows[start + pos]] = True


@njit(cache=True)
def _held_rings(views, ring_rows, held):
    """(n_lights, R) bool: every row ``ring_rows[light, position]`` of view ring ``r`` is
    ``held`` ((n,) bool)."""
    _, ring_start, ring_count, _ = views
    out = np.ones((ring_rows.shape[0], ring_start.shape[0]), np.bool_)
    for light in range(ring_rows.shape[0]):
        for r in range(ring_start.shape[0]):
            for i in range(ring_start[r], ring_start[r] + ring_count[r]):
                if not held[ring_rows[light, i]]:
                    out[light, r] = False
                    break
    return out


@njit(cache=True, parallel=True)
def used_rows(ring, tw, phi, l_idx, l_w, l_turn, views, ring_rows, scale, held):
    """(n,) bool: the rows (of ``ring_rows``) that a condition tap of a lit light points at
    (:func:`._kernels.used_rows` of these taps; scale (m, L, C), all 0 = off), but for
    rows ``held`` ((n,) bool) already: the taps of a light tap and view ring whose rows
    are all held are not located (the marks leave those rows out; others may be marked).

    A sample whose :func:`_row_key` is its predecessor's (same light) marks nothing
    new and is skipped. The marks are those of :func:`pairs` (a Catmull-Rom weight
    that came out exactly 0 off a sample would be marked: read, never used).
    """
    m, n_lights = l_idx.shape[0], l_idx.shape[1]
    n = held.shape[0]
    rings_held = _held_rings(views, ring_rows, held)
    n_blocks = (m + USED_BLOCK - 1) // USED_BLOCK
    marks = np.zeros((n_blocks, n), np.bool_)
    for blk in prange(n_blocks):
        key = np.empty(KEY, np.int64)
        prev = np.full((n_lights, KEY), -2, np.int64)  # -2: no predecessor yet
        lit = np.empty(16, np.bool_)
        for p in range(blk * USED_BLOCK, min((blk + 1) * USED_BLOCK, m)):
            for li in range(n_lights):
                if not _lit(scale, p, li):
                    continue
                for j in range(16):
                    lit[j] = l_w[p, li, j] != 0.0
                _row_key(
                    ring[p], tw[p], phi[p], l_idx[p, li], l_turn[p, li], lit, views, rings_held, key
                )
                same = True
                for e in range(KEY):
                    if key[e] != prev[li, e]:
                        same = False
                        prev[li, e] = key[e]
                if not same:
                    _mark_key(key, views, ring_rows, marks[blk])
    return any_row(marks)


@njit(cache=True)
def texel_order(st, start, smap, height, wide):
    """(G,) int64 the groups ``start`` (G + 1,) of samples ``st`` ordered by the exemplar
    texel (of ``height`` x ``wide``) of their first sample's first bilinear corner,
    row-major (a counting sort; ties keep their order). Groups in this order read
    nearby texel blocks one after another, so the blocks stay in cache; each group
    still writes only its own samples, so the order never reaches a value."""
    n = start.shape[0] - 1
    key = np.empty(n, np.int64)
    count = np.zeros(height * wide + 1, np.int64)
    for g in range(n):
        y, x = bilinear_texels(st, start[g], smap)[:2]
        key[g] = y * wide + x
        count[key[g] + 1] += 1
    for t in range(height * wide):
        count[t + 1] += count[t]
    order = np.empty(n, np.int64)
    for g in range(n):
        order[count[key[g]]] = g
        count[key[g]] += 1
    return order


@njit(cache=True)
def _texel_slot(b, base, n):
    """The position of texel block ``b`` among ``base[:n]``, appended when new: (position, n)."""
    for e in range(n):
        if base[e] == b:
            return e, n
    base[n] = b
    return n, n + 1


@njit(cache=True)
def _group_texels(st, s0, s1, smap, wide, block, where, base, bw):
    """The distinct exemplar texels the bilinear corners of samples ``s0:s1`` read:
    into ``base`` (n,) uint64 their blocks in the flattened texels
    (:func:`._kernels.bilinear_bases`), ``where[s - s0, c]`` the one of corner ``c``
    of sample ``s``, ``bw[s - s0, c]`` its bilinear weight; returns n."""
    n = 0
    for s in range(s0, s1):
        q = s - s0
        b0, b1, b2, b3, bw[q, 0], bw[q, 1], bw[q, 2], bw[q, 3] = bilinear_bases(
            st, s, smap, wide, block
        )
        where[q, 0], n = _texel_slot(b0, base, n)
        where[q, 1], n = _texel_slot(b1, base, n)
        where[q, 2], n = _texel_slot(b2, base, n)
        where[q, 3], n = _texel_slot(b3, base, n)
    return n


@njit(cache=True)
def _sum_two(flat, b0, b1, pair_off, pair_w, n, n_ch):
    """:func:`._kernels.sum_four` of two texel blocks (the same sums, in the same order)."""
    one, two = np.uint64(1), np.uint64(2)
    s0 = s1 = 0.0
    g0 = g1 = 0.0
    c0 = c1 = 0.0
    for i in range(n):
        t = pair_off[i]
        wk = pair_w[i]
        a0, a1 = b0 + t, b1 + t
        s0 += wk * flat[a0]
        s1 += wk * flat[a1]
        if n_ch == 3:
            g0 += wk * flat[a0 + one]
            g1 += wk * flat[a1 + one]
            c0 += wk * flat[a0 + two]
            c1 += wk * flat[a1 + two]
    return (s0, g0, c0), (s1, g1, c1)


@njit(cache=True)
def _sum_one(flat, b0, pair_off, pair_w, n, n_ch):
    """:func:`._kernels.sum_four` of one texel block (the same sums, in the same order)."""
    one, two = np.uint64(1), np.uint64(2)
    s0 = g0 = c0 = 0.0
    for i in range(n):
        a0 = b0 + pair_off[i]
        wk = pair_w[i]
        s0 += wk * flat[a0]
        if n_ch == 3:
            g0 += wk * flat[a0 + one]
            c0 += wk * flat[a0 + two]
    return s0, g0, c0


@njit(cache=True)
def _blend_four(flat, base, e, n_pos, pair_off, pair_w, k, n_ch, sums):
    """``sums[e:e + 4]`` (C of 3 columns): the blend of the texel rows at ``pair_off[:k]``
    with weights ``pair_w[:k]`` at the distinct texel blocks ``base[e:e + 4]`` (fewer at
    the end of the ``n_pos``), the four summed side by side (twelve independent sums).
    A tail of one or two texels is summed alone (:func:`_sum_one`, :func:`_sum_two`:
    a group's 6 or 9 texels, the commonest counts, would otherwise blend 2 or 3
    repeats)."""
    left = n_pos - e
    if left == 1:
        one = _sum_one(flat, base[e], pair_off, pair_w, k, n_ch)
        for c in range(3):
            sums[e, c] = one[c]
        return
    if left == 2:
        f0, f1 = _sum_two(flat, base[e], base[e + 1], pair_off, pair_w, k, n_ch)
        for c in range(3):
            sums[e, c] = f0[c]
            sums[e + 1, c] = f1[c]
        return
    b3 = base[min(e + 3, n_pos - 1)]
    found = sum_four(flat, base[e], base[e + 1], base[e + 2], b3, pair_off, pair_w, k, n_ch)
    for j in range(min(4, left)):
        for c in range(3):
            sums[e + j, c] = found[j][c]


@njit(cache=True, parallel=True)
def shade(st, start, ring, tw, phi, l_idx, l_w, l_turn, views, ring_rows, scale, texels, smap):
    """:func:`._kernels.shade` of these taps: the lights' BTF values (m, C) float32.

    The taps are those of groups of samples (G groups; the view parts (G,), (G, 4),
    (G,), the light parts (G, L, 16)): the samples of group ``g`` are
    ``start[g]:start[g + 1]`` ((G + 1,) int64, ascending) of ``st`` (m, 2) and
    ``scale`` (m, L, C). A group's condition taps (:func:`pairs`) are listed once;
    each distinct exemplar texel its samples' bilinear corners read is blended once
    (the rows summed in the taps' order), then each sample blends its four corners,
    clamps each light at 0, scales and adds: a group of one sample is the plain
    per-sample estimate, bit for bit. ``ring_rows`` (:func:`pairs`) holds texel rows
    (those of the pairs :func:`used_rows` marks); ``texels`` (H, W, k, C) float32
    C-contiguous. The groups are visited in :func:`texel_order`.
    """
    n_groups = start.shape[0] - 1
    m, n_lights = st.shape[0], l_idx.shape[1]
    n_ch = texels.shape[3]
    flat, wide, block, lanes = flat_texels(texels)
    order = texel_order(st, start, smap, texels.shape[0], wide)
    most = 1
    for g in range(n_groups):
        most = max(most, start[g + 1] - start[g])
    out = np.zeros((m, n_ch), np.float32)
    n_blocks = (n_groups + SHADE_BLOCK - 1) // SHADE_BLOCK
    for blk in prange(n_blocks):
        pair_row = np.empty(PAIRS, np.int64)
        pair_off = np.empty(PAIRS, np.uint64)  # pair_row times C: offsets in a block
        pair_w = np.empty(PAIRS)
        where = np.empty((most, 4), np.int64)
        bw = np.empty((most, 4))
        base = np.empty(4 * most, np.uint64)
        sums = np.empty((4 * most, 3))  # each distinct texel's blend of the rows
        acc = np.empty((most, 3))  # the lights' sum at each sample
        for i in range(blk * SHADE_BLOCK, min((blk + 1) * SHADE_BLOCK, n_groups)):
            g = order[i]
            s0, s1 = start[g], start[g + 1]
            n_pos = _group_texels(st, s0, s1, smap, wide, block, where, base, bw)
            acc[: s1 - s0] = 0.0
            for li in range(n_lights):
                lit = False
                for s in range(s0, s1):
                    lit = lit or _lit(scale, s, li)
                if not lit:
                    continue
                k = pairs(
                    ring[g],
                    tw[g],
                    phi[g],
                    l_idx[g, li],
                    l_w[g, li],
                    l_turn[g, li],
                    views,
                    ring_rows,
                    pair_row,
                    pair_w,
                )
                for j in range(k):
                    pair_off[j] = np.uint64(pair_row[j]) * lanes
                for e in range(0, n_pos, 4):
                    _blend_four(flat, base, e, n_pos, pair_off, pair_w, k, n_ch, sums)
                for s in range(s0, s1):
                    if not _lit(scale, s, li):
                        continue
                    q = s - s0
                    a, b, c, d = where[q, 0], where[q, 1], where[q, 2], where[q, 3]
                    for ch in range(n_ch):
                        v = (
                            bw[q, 0] * sums[a, ch]
                            + bw[q, 1] * sums[b, ch]
                            + bw[q, 2] * sums[c, ch]
                            + bw[q, 3] * sums[d, ch]
                        )
                        acc[q, ch] += scale[s, li, ch] * max(v, 0.0)
            for s in range(s0, s1):
                for ch in range(n_ch):
                    out[s, ch] = acc[s - s0, ch]
    return out
