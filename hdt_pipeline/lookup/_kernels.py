"""Numba kernels of the BTF lookup: point location in a triangulation of
directions (:func:`locate`), Catmull-Rom taps on theta rings (:func:`ring_taps`),
and the texel addressing of :func:`shade` (tile coordinates -> source map ->
exemplar texel, bilinear over the tile), for render and bake alike.

Determinism: every kernel writes one output row per query and never reduces
across queries. ``locate`` starts each walk from the simplex found for the
previous query of the same fixed-size block (blocks are independent), so the
simplex chosen, and hence every weight bit, does not depend on the thread count.
"""

from __future__ import annotations

import numpy as np

from ..halfbits import as_float32
from ..jit import njit, prange

#: Queries per independent block of ``locate`` (walks restart at each block).
LOCATE_BLOCK = 1024
#: Barycentric coordinates above -INSIDE_EPS count as inside a simplex.
INSIDE_EPS = 1e-12
#: A weight within SNAP_EPS of 1 becomes exactly 1 (a query on a sample).
SNAP_EPS = 1e-9
#: An angle (radians) within SNAP_ANGLE of a ring's theta or a sample's phi is on it
#: (measured tables such as ubo151 hold a ring's thetas to float32, ~6e-7 rad apart).
SNAP_ANGLE = 1e-6
TWO_PI = 2.0 * np.pi
INV_TWO_PI = 1.0 / TWO_PI


@njit(cache=True)
def _coords(transform, s, x, y, out):
    """Barycentric coordinates of (x, y) in simplex ``s`` (scipy Delaunay transform)."""
    dx = x - transform[s, 2, 0]
    dy = y - transform[s, 2, 1]
    out[0] = transform[s, 0, 0] * dx + transform[s, 0, 1] * dy
    out[1] = transform[s, 1, 0] * dx + transform[s, 1, 1] * dy
    out[2] = 1.0 - out[0] - out[1]


@njit(cache=True)
def _walk(x, y, transform, neighbors, start, bc):
    """Visibility walk from simplex ``start``; returns the simplex holding (x, y) or -1."""
    s = start
    n = transform.shape[0]
    for _ in range(n + 8):
        _coords(transform, s, x, y, bc)
        j = 0
        for c in range(1, 3):
            if bc[c] < bc[j]:
                j = c
        if bc[j] >= -INSIDE_EPS:
            return s
        nxt = neighbors[s, j]
        if nxt < 0:
            return -1
        s = nxt
    # a walk that does not settle (degenerate input): take the simplex of largest min coordinate
    best, best_min = -1, -np.inf
    for t in range(n):
        _coords(transform, t, x, y, bc)
        m = min(bc[0], bc[1], bc[2])
        if m > best_min:
            best, best_min = t, m
    return best if best_min >= -INSIDE_EPS else -1


@njit(cache=True)
def _to_hull(vertices, edges, x, y, idx, w):
    """Weights of the point of the hull boundary nearest to (x, y) (two taps, third 0)."""
    best = np.inf
    for e in range(edges.shape[0]):
        a, b = edges[e, 0], edges[e, 1]
        ex = vertices[b, 0] - vertices[a, 0]
        ey = vertices[b, 1] - vertices[a, 1]
        ll = ex * ex + ey * ey
        t = 0.0 if ll == 0.0 else ((x - vertices[a, 0]) * ex + (y - vertices[a, 1]) * ey) / ll
        t = min(max(t, 0.0), 1.0)
        dx = vertices[a, 0] + t * ex - x
        dy = vertices[a, 1] + t * ey - y
        d = dx * dx + dy * dy
        if d < best:
            best = d
            idx[0], idx[1], idx[2] = a, b, a
            w[0], w[1], w[2] = 1.0 - t, t, 0.0


@njit(cache=True)
def _clean(w):
    """Clip tiny negatives, renormalise to sum 1, snap a near-1 weight to exactly 1."""
    total = 0.0
    for c in range(3):
        w[c] = max(w[c], 0.0)
        total += w[c]
    for c in range(3):
        w[c] /= total
    for c in range(3):
        if w[c] >= 1.0 - SNAP_EPS:
            for d in range(3):
                w[d] = 0.0
            w[c] = 1.0


@njit(cache=True)
def _horizon_unit(x, y, z, out):
    """Normalise (x, y, z) into ``out``, moving z < 0 to the horizon; 0 vector -> (1, 0, 0)."""
    if z < 0.0:
        z = 0.0
    n = np.sqrt(x * x + y * y + z * z)
    if n == 0.0:
        out[0], out[1], out[2] = 1.0, 0.0, 0.0
    else:
        out[0], out[1], out[2] = x / n, y / n, z / n


@njit(cache=True, parallel=True)
def above_horizon(vectors):
    """Local vectors (m, 3) -> unit vectors on or above the horizon (m, 3), and (m,) z > 0."""
    m = vectors.shape[0]
    out = np.empty((m, 3))
    up = np.empty(m, np.bool_)
    for q in prange(m):
        up[q] = vectors[q, 2] > 0.0
        _horizon_unit(vectors[q, 0], vectors[q, 1], vectors[q, 2], out[q])
    return out, up


@njit(cache=True)
def _at_corners(corner, f, b0, b1, b2, c):
    """Channel ``c`` of per-corner values (T, 3, D) on triangle ``f`` at barycentrics."""
    return b0 * corner[f, 0, c] + b1 * corner[f, 1, c] + b2 * corner[f, 2, c]


@njit(cache=True)
def _direction(corner, f, b0, b1, b2, out):
    """The per-corner unit vectors (T, 3, 3) interpolated on triangle ``f`` (not the angles:
    no 0 / 2 pi wrap) and normalised into ``out`` as :func:`above_horizon` does; z > 0."""
    x = _at_corners(corner, f, b0, b1, b2, 0)
    y = _at_corners(corner, f, b0, b1, b2, 1)
    z = _at_corners(corner, f, b0, b1, b2, 2)
    _horizon_unit(x, y, z, out)
    return z > 0.0


@njit(cache=True, parallel=True)
def vertex_shading(st_c, view_c, light_c, below_c, rad, face, bary):
    """What samples need from the BTF, from an asset's per-corner angles, in one pass.

    Parameters
    ----------
    st_c : (T, 3, 2), view_c : (T, 3, 3) float64 per-corner texture coordinates and unit
        view vectors (local frame); light_c : (L, T, 3, 3), below_c : (L, T, 3) float64
        each light's unit vectors and below-horizon flags
    rad : (L, C) float64 each light's radiance
    face : (m,) int32, bary : (m, 3) float64 the samples' triangles and barycentrics

    Returns
    -------
    st : (m, 2); view : (m, 3); light : (m, L, 3) unit vectors on or above the horizon;
    scale : (m, L, C) float64 ``(1 - below) * rad`` where the light is above the horizon,
    else 0 (a distant light's irradiance; :mod:`..shading` applies a sphere's falloff)
    """
    m, n_lights, n_ch = face.shape[0], light_c.shape[0], rad.shape[1]
    st = np.empty((m, 2))
    view = np.empty((m, 3))
    light = np.empty((m, n_lights, 3))
    scale = np.empty((m, n_lights, n_ch))
    for q in prange(m):
        f = face[q]
        b0, b1, b2 = bary[q, 0], bary[q, 1], bary[q, 2]
        for c in range(2):
            st[q, c] = _at_corners(st_c, f, b0, b1, b2, c)
        _direction(view_c, f, b0, b1, b2, view[q])
        for li in range(n_lights):
            up = _direction(light_c[li], f, b0, b1, b2, light[q, li])
            below = b0 * below_c[li, f, 0] + b1 * below_c[li, f, 1] + b2 * below_c[li, f, 2]
            lit = (1.0 - below) if up else 0.0
            for c in range(n_ch):
                scale[q, li, c] = lit * rad[li, c]
    return st, view, light, scale


@njit(cache=True, parallel=True)
def locate(vectors, vertices, simplices, transform, neighbors, hull_edges):
    """Barycentric taps of directions in a Delaunay triangulation of the polar plane.

    A direction goes to ``(theta cos phi, theta sin phi)``; points outside the
    triangulation are projected on its boundary.

    Parameters
    ----------
    vectors : (m, 3) float64 unit query vectors in the local frame, z >= 0
    vertices : (n, 2) float64 triangulated points
    simplices, neighbors : (s, 3) int32 (scipy.spatial.Delaunay)
    transform : (s, 3, 2) float64 (scipy.spatial.Delaunay.transform)
    hull_edges : (e, 2) int32 boundary edges (vertex indices)

    Returns
    -------
    idx : (m, 3) int64 vertex indices; w : (m, 3) float64 weights summing to 1
    """
    m = vectors.shape[0]
    idx = np.zeros((m, 3), np.int64)
    w = np.zeros((m, 3))
    n_blocks = (m + LOCATE_BLOCK - 1) // LOCATE_BLOCK
    for b in prange(n_blocks):
        bc = np.empty(3)
        hint = np.int64(0)
        for q in range(b * LOCATE_BLOCK, min((b + 1) * LOCATE_BLOCK, m)):
            vx, vy = vectors[q, 0], vectors[q, 1]
            rho = np.sqrt(vx * vx + vy * vy)
            x = y = 0.0
            if rho > 0.0:
                theta = np.arctan2(rho, vectors[q, 2])
                x, y = theta * vx / rho, theta * vy / rho
            s = _walk(x, y, transform, neighbors, hint, bc)
            if s >= 0:
                hint = s
                for c in range(3):
                    idx[q, c] = simplices[s, c]
                    w[q, c] = bc[c]
            else:
                _to_hull(vertices, hull_edges, x, y, idx[q], w[q])
            _clean(w[q])
    return idx, w


@njit(cache=True)
def catmull_rom(k0, k1, k2, k3, has0, has3, x):
    """Weights ``(w0, w1, w2, w3)`` of the non-uniform Catmull-Rom (cubic Hermite)
    spline at ``x`` in [k1, k2].

    The knots ``k0 < k1 < k2 < k3`` carry the values ``p0..p3``; the tangent at
    ``k1`` is ``(p2 - p0) / (k2 - k0)`` and at ``k2`` ``(p3 - p1) / (k3 - k1)``. A
    missing end knot (``has0`` / ``has3`` False; its weight is 0) makes that
    tangent one-sided, ``(p2 - p1) / (k2 - k1)``. The weights sum to 1; ``x``
    within ``SNAP_ANGLE`` of ``k1`` or ``k2`` is moved onto it (weight exactly 1 there).
    """
    if x - k1 <= SNAP_ANGLE:
        x = k1
    elif k2 - x <= SNAP_ANGLE:
        x = k2
    h = k2 - k1
    s = (x - k1) / h
    s2 = s * s
    s3 = s2 * s
    h10 = s3 - 2.0 * s2 + s
    h11 = s3 - s2
    w0, w1, w2, w3 = 0.0, 2.0 * s3 - 3.0 * s2 + 1.0, -2.0 * s3 + 3.0 * s2, 0.0
    if has0:
        g = h10 * h / (k2 - k0)
        w0 -= g
        w2 += g
    else:
        w1 -= h10
        w2 += h10
    if has3:
        g = h11 * h / (k3 - k1)
        w1 -= g
        w3 += g
    else:
        w1 -= h11
        w2 += h11
    return w0, w1, w2, w3


@njit(cache=True)
def _wrap(r, count):
    """``r mod count`` and the number of whole turns ``floor(r / count)``, for
    ``-count <= r < 2 count`` (no integer division: it is the hot loop's cost)."""
    if r < 0:
        return r + count, -1
    if r >= count:
        return r - count, 1
    return r, 0


@njit(cache=True)
def phi_knots(phis, start, count, phase):
    """The 4 samples of a ring (count >= 2) around ``phase`` in [0, 2 pi): their
    positions in ``phis`` and their phis unwrapped around ``phase`` (ascending)."""
    # k: the last sample at or below phase (-1: below the first, wrapping); guessed
    # as on an evenly spaced ring, then walked to the samples (exact on any ring)
    two_pi = 2.0 * np.pi
    k = int(np.floor((phase - phis[start]) * (count / two_pi)))
    k = min(max(k, -1), count - 1)
    while k + 1 < count and phis[start + k + 1] <= phase:
        k += 1
    while k >= 0 and phis[start + k] > phase:
        k -= 1
    j0, t0 = _wrap(k - 1, count)
    j1, t1 = _wrap(k, count)
    j2, t2 = _wrap(k + 1, count)
    j3, t3 = _wrap(k + 2, count)
    return (
        (start + j0, start + j1, start + j2, start + j3),
        (
            phis[start + j0] + two_pi * t0,
            phis[start + j1] + two_pi * t1,
            phis[start + j2] + two_pi * t2,
            phis[start + j3] + two_pi * t3,
        ),
    )


@njit(cache=True)
def _ring_phi_taps(phis, members, start, count, phase, slot, w_ring, q, idx, w, turn):
    """The 4 Catmull-Rom taps in phi of one ring (periodic), scaled by ``w_ring``,
    into row ``q`` of ``idx`` and ``w``; ``turn``: the query's phase minus each tap's
    phi (0 for the pole, a ring of one direction)."""
    base = 4 * slot
    if count == 1:
        idx[q, base] = members[start]
        w[q, base] = w_ring
        turn[q, base] = 0.0  # the pole: every azimuth is its own
        return
    at, knots = phi_knots(phis, start, count, phase)
    cw = catmull_rom(knots[0], knots[1], knots[2], knots[3], True, True, phase)
    for c in range(4):
        turn[q, base + c] = phase - knots[c]
        idx[q, base + c] = members[at[c]]
        w[q, base + c] = w_ring * cw[c]


@njit(cache=True)
def _angles(vx, vy, vz):
    """theta and phi (0 at the pole) of a unit vector."""
    rho = np.sqrt(vx * vx + vy * vy)
    return np.arctan2(rho, vz), (np.arctan2(vy, vx) if rho > 0.0 else 0.0)


@njit(cache=True)
def _wrap_phase(a):
    """``a`` mod 2 pi, in [0, 2 pi] (2 pi only by rounding)."""
    return a - TWO_PI * np.floor(a * INV_TWO_PI)


@njit(cache=True)
def _theta_taps(theta, ring_theta, first):
    """The ring ``i`` at or below ``theta`` and the Catmull-Rom weights of rings
    ``i - 1 .. i + 2`` (weight 1 on ring ``i`` beyond the outer or inner ring)."""
    n_rings = ring_theta.shape[0]
    if theta >= ring_theta[n_rings - 1] or n_rings == 1:
        return n_rings - 1, (0.0, 1.0, 0.0, 0.0)
    if theta <= ring_theta[first]:
        return first, (0.0, 1.0, 0.0, 0.0)
    i = first
    while ring_theta[i + 1] <= theta:
        i += 1
    has0 = i >= 1
    has3 = i + 2 < n_rings
    tw = catmull_rom(
        ring_theta[i - 1] if has0 else 0.0,
        ring_theta[i],
        ring_theta[i + 1],
        ring_theta[i + 2] if has3 else 0.0,
        has0,
        has3,
        theta,
    )
    return i, tw


@njit(cache=True, parallel=True)
def ring_taps(vectors, ring_theta, ring_start, ring_count, ring_shift, first, phis, members):
    """Separable Catmull-Rom taps (theta rings x phi) of unit directions.

    Parameters
    ----------
    vectors : (m, 3) float64 unit query vectors, z >= 0
    ring_theta : (R,) float64 ascending ring thetas (a mirrored ring at -theta_1
        first when the set holds the pole; see :mod:`..rings`)
    ring_start, ring_count : (R,) int64 slice of ``phis`` / ``members`` of each ring
    ring_shift : (R,) float64 added to a query's phi on that ring (pi when mirrored)
    first : int, the first ring that is not a mirror (queries below it clamp to it)
    phis : (N,) float64 each ring's phis ascending in [0, 2 pi), rings one after another
    members : (N,) int64 the direction index of each

    Returns
    -------
    idx : (m, 16) int64 direction taps, 4 rings x 4 phi (unused: index 0, weight 0);
    w : (m, 16) float64 weights summing to 1 (negative lobes included);
    turn : (m, 16) float64 the query's azimuth on the tap's ring minus the tap's own
        (radians; the rotation about the normal that takes the tap onto the query's
        azimuth, :mod:`..relative`)
    """
    m = vectors.shape[0]
    idx = np.zeros((m, 16), np.int64)
    w = np.zeros((m, 16))
    turn = np.zeros((m, 16))
    n_rings = ring_theta.shape[0]
    for q in prange(m):
        theta, phi = _angles(vectors[q, 0], vectors[q, 1], vectors[q, 2])
        i, tw = _theta_taps(theta, ring_theta, first)
        for slot in range(4):
            r = i - 1 + slot
            if tw[slot] == 0.0 or r < 0 or r >= n_rings:
                continue
            phase = _wrap_phase(phi + ring_shift[r])
            _ring_phi_taps(
                phis, members, ring_start[r], ring_count[r], phase, slot, tw[slot], q, idx, w, turn
            )
    return idx, w, turn


@njit(cache=True)
def _lit(scale, p, li):
    for c in range(scale.shape[2]):
        if scale[p, li, c] != 0.0:
            return True
    return False


@njit(cache=True)
def _same_taps(a_idx, a_w, b_idx, b_w, p, la, li):
    """Pixel ``p`` has the taps (and zero pattern) of pixel ``p - 1`` for light ``li``."""
    for a in range(a_idx.shape[2]):
        if a_idx[p, la, a] != a_idx[p - 1, la, a] or (a_w[p, la, a] == 0.0) != (
            a_w[p - 1, la, a] == 0.0
        ):
            return False
    for b in range(b_idx.shape[2]):
        if b_idx[p, li, b] != b_idx[p - 1, li, b] or (b_w[p, li, b] == 0.0) != (
            b_w[p - 1, li, b] == 0.0
        ):
            return False
    return True


@njit(cache=True)
def any_row(marks):
    """(b, n) bool -> (n,) bool: whether any row marks each column (element loops:
    an array ``|=`` would compile numba's broadcasting and shape-error code)."""
    used = np.zeros(marks.shape[1], np.bool_)
    for blk in range(marks.shape[0]):
        for r in range(marks.shape[1]):
            if marks[blk, r]:
                used[r] = True
    return used


@njit(cache=True)
def store_sum(out, p, acc):
    """``out[p] = acc[:C]`` and then ``acc[:] = 0`` (C = ``out.shape[1]``), by elements."""
    for c in range(out.shape[1]):
        out[p, c] = acc[c]
    for c in range(acc.shape[0]):
        acc[c] = 0.0


#: Pixels per independent block of ``used_rows`` (each block marks its own rows).
USED_BLOCK = 16384


@njit(cache=True, parallel=True)
def used_rows(a_idx, a_w, b_idx, b_w, table, scale, n):
    """(n,) bool: the rows that a tap of non-zero weight of a lit light points at.

    a_idx, a_w : (m, La, Ka) and b_idx, b_w : (m, L, Kb) factored taps (La = 1: the
    same ``a`` taps for every light), condition ``table[a, b]`` with weight
    ``a_w * b_w``; scale : (m, L, C) (all 0 = the light is off).
    """
    m, n_lights, kb = b_idx.shape
    ka = a_idx.shape[2]
    per_light = a_idx.shape[1] > 1
    n_blocks = (m + USED_BLOCK - 1) // USED_BLOCK
    marks = np.zeros((n_blocks, n), np.bool_)
    for blk in prange(n_blocks):
        for p in range(blk * USED_BLOCK, min((blk + 1) * USED_BLOCK, m)):
            for li in range(n_lights):
                if not _lit(scale, p, li):
                    continue
                la = li if per_light else 0
                if p > blk * USED_BLOCK and _same_taps(a_idx, a_w, b_idx, b_w, p, la, li):
                    continue  # the previous pixel marked these rows already
                for a in range(ka):
                    if a_w[p, la, a] == 0.0:
                        continue
                    row = table[a_idx[p, la, a]]
                    for b in range(kb):
                        if b_w[p, li, b] != 0.0:
                            marks[blk, row[b_idx[p, li, b]]] = True
    return any_row(marks)


@njit(cache=True, parallel=True)
def put_gained(texels, raw, gains, k0):
    """``texels[y, x, k0 + r, c] = raw[r, y, x, c] * gains[r]`` in float32: conditions
    ``raw`` (k, H, W, C) (float32, or float16 as its uint16 bits,
    :func:`~hdt_pipeline.halfbits.as_float32`) times their gains (k,) float32, into
    the texel-major (H, W, K, C) float32 ``texels`` at rows ``k0 .. k0 + k``."""
    k, h, w, n_ch = raw.shape
    for y in prange(h):
        for r in range(k):
            g = gains[r]
            for x in range(w):
                for c in range(n_ch):
                    texels[y, x, k0 + r, c] = as_float32(raw[r, y, x, c]) * g


#: Pixels per block of :func:`shade` (each block has its own scratch of light taps).
SHADE_BLOCK = 256


@njit(cache=True)
def bilinear_texels(st, p, smap):
    """The exemplar texels of the four bilinear corners around sample ``p`` of ``st``
    (tile units, wrapping) through the source map, and their weights: (y00, x00, y01,
    x01, y10, x10, y11, x11, w00, w01, w10, w11)."""
    ho, wo = smap.shape[0], smap.shape[1]
    u = (st[p, 0] - np.floor(st[p, 0])) * wo - 0.5
    v = (1.0 - (st[p, 1] - np.floor(st[p, 1]))) * ho - 0.5
    c0 = np.floor(u)
    r0 = np.floor(v)
    fx = u - c0
    fy = v - r0
    ca = (int(c0) % wo + wo) % wo
    cb = (ca + 1) % wo
    ra = (int(r0) % ho + ho) % ho
    rb = (ra + 1) % ho
    return (
        smap[ra, ca, 0],
        smap[ra, ca, 1],
        smap[ra, cb, 0],
        smap[ra, cb, 1],
        smap[rb, ca, 0],
        smap[rb, ca, 1],
        smap[rb, cb, 0],
        smap[rb, cb, 1],
        (1.0 - fy) * (1.0 - fx),
        (1.0 - fy) * fx,
        fy * (1.0 - fx),
        fy * fx,
    )


@njit(cache=True)
def texel_base(y, x, wide, block):
    """Where exemplar texel ``(y, x)``'s block of ``block`` values starts in the flattened
    texels (:func:`flat_texels`), as uint64 (an unsigned index is used as it is; a signed
    one is wrapped at every read, which keeps the blend's loops slow)."""
    return np.uint64(y * wide + x) * block


@njit(cache=True)
def flat_texels(texels):
    """(H, W, k, C) float32 texels -> (H * W * k * C,) the same memory, the width W, the
    block size k * C and the channel stride C as uint64: texel ``(y, x)``'s row ``t``
    channel ``c`` is at ``texel_base(y, x, W, block) + t * C + c``."""
    h, w, k, n_ch = texels.shape
    return texels.reshape(h * w * k * n_ch), w, np.uint64(k * n_ch), np.uint64(n_ch)


@njit(cache=True)
def bilinear_bases(st, p, smap, wide, block):
    """The blocks of the four bilinear corners around sample ``p`` (:func:`bilinear_texels`)
    in the flattened texels (:func:`texel_base`) and their bilinear weights: (b00, b01,
    b10, b11, w00, w01, w10, w11)."""
    y00, x00, y01, x01, y10, x10, y11, x11, w00, w01, w10, w11 = bilinear_texels(st, p, smap)
    return (
        texel_base(y00, x00, wide, block),
        texel_base(y01, x01, wide, block),
        texel_base(y10, x10, wide, block),
        texel_base(y11, x11, wide, block),
        w00,
        w01,
        w10,
        w11,
    )


@njit(cache=True)
def add_light(acc, scale, v):
    """``acc[c] += scale[c] * v[c]`` over the channels of ``scale`` (C,) (``v``: (3,) tuple)."""
    for c in range(scale.shape[0]):
        acc[c] += scale[c] * v[c]


@njit(cache=True)
def sum_four(flat, b0, b1, b2, b3, pair_off, pair_w, n, n_ch):
    """The rows at offsets ``pair_off[:n]`` (uint64, row times C) of the four texel blocks
    starting at ``b0..b3`` of ``flat`` (:func:`flat_texels`), weighted by ``pair_w[:n]``,
    the four blocks summed side by side (twelve independent sums, float64, in the rows'
    order): ((r, g, b) of ``b0``, ... of ``b3``), the g and b sums 0 when C = 1."""
    one, two = np.uint64(1), np.uint64(2)
    s0 = s1 = s2 = s3 = 0.0
    g0 = g1 = g2 = g3 = 0.0
    c0 = c1 = c2 = c3 = 0.0
    for i in range(n):
        t = pair_off[i]
        wk = pair_w[i]
        a0, a1, a2, a3 = b0 + t, b1 + t, b2 + t, b3 + t
        s0 += wk * flat[a0]
        s1 += wk * flat[a1]
        s2 += wk * flat[a2]
        s3 += wk * flat[a3]
        if n_ch == 3:
            g0 += wk * flat[a0 + one]
            g1 += wk * flat[a1 + one]
            g2 += wk * flat[a2 + one]
            g3 += wk * flat[a3 + one]
            c0 += wk * flat[a0 + two]
            c1 += wk * flat[a1 + two]
            c2 += wk * flat[a2 + two]
            c3 += wk * flat[a3 + two]
    return (s0, g0, c0), (s1, g1, c1), (s2, g2, c2), (s3, g3, c3)


@njit(cache=True)
def blend_pairs(flat, corners, pair_off, pair_w, n, n_ch):
    """One light's blend of the texel rows at ``pair_off[:n]`` with weights ``pair_w[:n]``
    at the bilinear ``corners`` (:func:`bilinear_bases`), each channel clamped at 0:
    (v0, v1, v2) (v1 = v2 = 0 when C = 1). The rows are summed at each corner
    (:func:`sum_four`), then the corners blended."""
    b00, b01, b10, b11, w00, w01, w10, w11 = corners
    c00, c01, c10, c11 = sum_four(flat, b00, b01, b10, b11, pair_off, pair_w, n, n_ch)
    v0 = max(w00 * c00[0] + w01 * c01[0] + w10 * c10[0] + w11 * c11[0], 0.0)
    if n_ch != 3:
        return v0, 0.0, 0.0
    v1 = max(w00 * c00[1] + w01 * c01[1] + w10 * c10[1] + w11 * c11[1], 0.0)
    v2 = max(w00 * c00[2] + w01 * c01[2] + w10 * c10[2] + w11 * c11[2], 0.0)
    return v0, v1, v2


@njit(cache=True, parallel=True)
def shade(st, a_idx, a_w, b_idx, b_w, rows, scale, texels, smap):
    """Sum of the lights' BTF values at each pixel, bilinear over the tile.

    Parameters
    ----------
    st : (m, 2) float64 texture coordinates in tile units (frac = position in the tile)
    a_idx, a_w : (m, La, Ka), b_idx, b_w : (m, L, Kb) factored taps (La = 1: the same
        ``a`` taps for every light): texel row ``rows[a, b]`` with weight
        ``a_w * b_w`` (0 = unused tap; weights may be negative)
    rows : (na, nb) int64 index in ``texels`` of each (a, b) pair (only the pairs
        :func:`used_rows` marks are read)
    scale : (m, L, C) float64 per-light factor (all 0 = light off: not read)
    texels : (H, W, k, C) float32 C-contiguous, the conditions read from the store, each
        times its gain (the inverse of its light cosine, :func:`~.gains.tap_gains`),
        texel-major (the taps of one pixel read one contiguous block per texel)
    smap : (Ho, Wo, 2) int32 source map of the tile into the exemplar

    Each light's blend is clamped at 0 (a negative lobe never darkens below black)
    before it is scaled and added. C is 1 or 3 (the channels the renderer takes).
    The light taps of non-zero weight are listed once per pixel and light; the taps
    are summed at each of the four bilinear corners (one corner's texel block at a
    time stays in cache), then the corners are blended.

    Returns
    -------
    (m, C) float32
    """
    m, n_lights, kb = b_idx.shape
    ka = a_idx.shape[2]
    per_light = a_idx.shape[1] > 1
    n_ch = texels.shape[3]
    flat, wide, block, lanes = flat_texels(texels)
    out = np.zeros((m, n_ch), np.float32)
    n_blocks = (m + SHADE_BLOCK - 1) // SHADE_BLOCK
    for blk in prange(n_blocks):
        b_row = np.empty(kb, np.int64)  # the light taps of non-zero weight
        b_wt = np.empty(kb)
        pair_off = np.empty(ka * kb, np.uint64)  # the texel rows of one light's blend
        pair_w = np.empty(ka * kb)
        acc = np.zeros(3)  # the lights' sum at one pixel
        for p in range(blk * SHADE_BLOCK, min((blk + 1) * SHADE_BLOCK, m)):
            corners = bilinear_bases(st, p, smap, wide, block)
            for li in range(n_lights):
                if not _lit(scale, p, li):
                    continue
                la = li if per_light else 0
                nb = 0
                for b in range(kb):
                    if b_w[p, li, b] != 0.0:
                        b_row[nb] = b_idx[p, li, b]
                        b_wt[nb] = b_w[p, li, b]
                        nb += 1
                n = np.int64(0)
                for a in range(ka):
                    wa = a_w[p, la, a]
                    if wa == 0.0:
                        continue
                    row_a = rows[a_idx[p, la, a]]
                    for j in range(nb):
                        pair_off[n] = np.uint64(row_a[b_row[j]]) * lanes
                        pair_w[n] = wa * b_wt[j]
                        n += 1
                v = blend_pairs(flat, corners, pair_off, pair_w, n, n_ch)
                add_light(acc, scale[p, li], v)
            store_sum(out, p, acc)
    return out


@njit(cache=True)
def _mean_direction(vectors, s0, s1, out):
    """The normalised sum of unit vectors ``vectors[s0:s1]`` (m, 3) into ``out`` (3,);
    False when they cancel out."""
    x = y = z = 0.0
    for s in range(s0, s1):
        x += vectors[s, 0]
        y += vectors[s, 1]
        z += vectors[s, 2]
    n = np.sqrt(x * x + y * y + z * z)
    if n == 0.0:
        return False
    out[0], out[1], out[2] = x / n, y / n, z / n
    return True


@njit(cache=True)
def _all_near(vectors, s0, s1, mean, cos_limit):
    """Every one of ``vectors[s0:s1]`` has a cosine of at least ``cos_limit`` with ``mean``."""
    for s in range(s0, s1):
        if vectors[s, 0] * mean[0] + vectors[s, 1] * mean[1] + vectors[s, 2] * mean[2] < cos_limit:
            return False
    return True


@njit(cache=True)
def _share(view, lights, s0, s1, mean, cos_limit):
    """Whether samples ``s0:s1`` (two or more) share their directions: the means of their
    view and of each light's into ``mean`` (L + 1, 3), every one within ``cos_limit``."""
    if s1 - s0 < 2 or not _mean_direction(view, s0, s1, mean[0]):
        return False
    if not _all_near(view, s0, s1, mean[0], cos_limit):
        return False
    for li in range(lights.shape[0]):
        if not _mean_direction(lights[li], s0, s1, mean[li + 1]):
            return False
        if not _all_near(lights[li], s0, s1, mean[li + 1], cos_limit):
            return False
    return True


@njit(cache=True)
def _put_group(view, lights, s0, s1, share, mean, bounds, g_view, g_lights, n):
    """Write samples ``s0:s1`` as one group at ``mean`` (``share``) or as groups of one
    sample each, from group ``n`` on; returns the next group's index."""
    for s in range(s0, s0 + 1 if share else s1):
        bounds[n] = s
        for c in range(3):
            g_view[n, c] = mean[0, c] if share else view[s, c]
            for li in range(lights.shape[0]):
                g_lights[li, n, c] = mean[li + 1, c] if share else lights[li, s, c]
        n += 1
    return n


@njit(cache=True)
def share_directions(view, lights, start, blocks, cos_limit):
    """The directions the samples of each group share (:func:`..shading.shared_directions`).

    Parameters
    ----------
    view : (m, 3) float64 unit vectors; lights : (L, m, 3) float64 unit vectors, a light a slab
    start : (G + 1,) int64 ascending group bounds
    blocks : (B + 1,) int64 ascending bounds of blocks of groups (``blocks[-1] == G``): a
        block's samples share when they all may, else each of its groups is tried alone
    cos_limit : float

    Returns
    -------
    start : (G' + 1,) int64; view : (G', 3); lights : (L, G', 3) float64
    """
    n_lights, m = lights.shape[0], view.shape[0]
    bounds = np.empty(m + 1, np.int64)
    g_view = np.empty((m, 3))
    g_lights = np.empty((n_lights, m, 3))
    mean = np.empty((n_lights + 1, 3))
    n = 0
    for b in range(blocks.shape[0] - 1):
        g0, g1 = blocks[b], blocks[b + 1]
        s0, s1 = start[g0], start[g1]
        if g1 - g0 > 1 and _share(view, lights, s0, s1, mean, cos_limit):
            n = _put_group(view, lights, s0, s1, True, mean, bounds, g_view, g_lights, n)
            continue
        for g in range(g0, g1):
            s0, s1 = start[g], start[g + 1]
            share = _share(view, lights, s0, s1, mean, cos_limit)
            n = _put_group(view, lights, s0, s1, share, mean, bounds, g_view, g_lights, n)
    bounds[n] = m
    return bounds[: n + 1].copy(), g_view[:n].copy(), g_lights[:, :n].copy()
