"""Numba kernels of the BTF lookup: point location in a triangulation of
directions, and the texel addressing of :func:`shade` (tile coordinates ->
source map -> exemplar texel, bilinear over the tile), for render and bake alike.

Determinism: both kernels write one output row per query and never reduce
across queries. ``locate`` starts each walk from the simplex found for the
previous query of the same fixed-size block (blocks are independent), so the
simplex chosen, and hence every weight bit, does not depend on the thread count.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

#: Queries per independent block of ``locate`` (walks restart at each block).
LOCATE_BLOCK = 1024
#: Barycentric coordinates above -INSIDE_EPS count as inside a simplex.
INSIDE_EPS = 1e-12
#: A weight within SNAP_EPS of 1 becomes exactly 1 (a query on a sample).
SNAP_EPS = 1e-9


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


@njit(cache=True, parallel=True)
def interpolate_directions(corner, face, bary):
    """Per-corner unit vectors (T, 3, 3) at pixels, as :func:`above_horizon` returns them.

    The vectors are interpolated (not the angles: no 0 / 2 pi wrap) and normalised.
    """
    m = face.shape[0]
    out = np.empty((m, 3))
    up = np.empty(m, np.bool_)
    for q in prange(m):
        f = face[q]
        b0, b1, b2 = bary[q, 0], bary[q, 1], bary[q, 2]
        x = b0 * corner[f, 0, 0] + b1 * corner[f, 1, 0] + b2 * corner[f, 2, 0]
        y = b0 * corner[f, 0, 1] + b1 * corner[f, 1, 1] + b2 * corner[f, 2, 1]
        z = b0 * corner[f, 0, 2] + b1 * corner[f, 1, 2] + b2 * corner[f, 2, 2]
        up[q] = z > 0.0
        _horizon_unit(x, y, z, out[q])
    return out, up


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
        hint = 0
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


@njit(cache=True, parallel=True)
def product_taps(view_idx, view_w, light_idx, light_w, condition_of):
    """3 view taps x 3 light taps -> 9 condition taps per light.

    view_idx, view_w : (m, 3); light_idx, light_w : (m, L, 3);
    condition_of : (n_views, n_lights) int64 condition row.
    Returns idx (m, L, 9) int64 and w (m, L, 9) float64, view-major.
    """
    m, n_lights = light_idx.shape[0], light_idx.shape[1]
    idx = np.zeros((m, n_lights, 9), np.int64)
    w = np.zeros((m, n_lights, 9))
    for q in prange(m):
        for li in range(n_lights):
            for a in range(3):
                for b in range(3):
                    idx[q, li, 3 * a + b] = condition_of[view_idx[q, a], light_idx[q, li, b]]
                    w[q, li, 3 * a + b] = view_w[q, a] * light_w[q, li, b]
    return idx, w


@njit(cache=True)
def _lit(scale, p, li):
    for c in range(scale.shape[2]):
        if scale[p, li, c] != 0.0:
            return True
    return False


@njit(cache=True)
def used_rows(idx, w, scale, n):
    """(n,) bool: the rows that a tap of positive weight of a lit light points at.

    idx, w : (m, L, K) taps and weights; scale : (m, L, C) (all 0 = the light is off).
    """
    used = np.zeros(n, np.bool_)
    m, n_lights, n_taps = idx.shape
    for p in range(m):
        for li in range(n_lights):
            if not _lit(scale, p, li):
                continue
            for k in range(n_taps):
                if w[p, li, k] > 0.0:
                    used[idx[p, li, k]] = True
    return used


@njit(cache=True, parallel=True)
def shade(st, taps, weights, scale, row_of, texels, smap):
    """Sum of the lights' BTF values at each pixel, bilinear over the tile.

    Parameters
    ----------
    st : (m, 2) float64 texture coordinates in tile units (frac = position in the tile)
    taps : (m, L, K) int64 condition taps per light
    weights : (m, L, K) float64 condition weights (0 = unused tap)
    scale : (m, L, C) float64 per-light irradiance factor (all 0 = light off: not read)
    row_of : (n,) int64 row of ``texels`` holding each condition (those :func:`used_rows` marks)
    texels : (k, H, W, C) float32 the conditions read from the store
    smap : (Ho, Wo, 2) int32 source map of the tile into the exemplar

    Returns
    -------
    (m, C) float32
    """
    m, n_lights, n_taps = taps.shape
    ho, wo = smap.shape[0], smap.shape[1]
    n_ch = texels.shape[3]
    out = np.zeros((m, n_ch), np.float32)
    for p in prange(m):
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
        # the four source texels and their bilinear weights
        s00r, s00c = smap[ra, ca, 0], smap[ra, ca, 1]
        s01r, s01c = smap[ra, cb, 0], smap[ra, cb, 1]
        s10r, s10c = smap[rb, ca, 0], smap[rb, ca, 1]
        s11r, s11c = smap[rb, cb, 0], smap[rb, cb, 1]
        w00 = (1.0 - fy) * (1.0 - fx)
        w01 = (1.0 - fy) * fx
        w10 = fy * (1.0 - fx)
        w11 = fy * fx
        for c in range(n_ch):
            acc = 0.0
            for li in range(n_lights):
                if scale[p, li, c] == 0.0:
                    continue
                val = 0.0
                for k in range(n_taps):
                    wk = weights[p, li, k]
                    if wk <= 0.0:
                        continue
                    t = row_of[taps[p, li, k]]
                    val += wk * (
                        w00 * texels[t, s00r, s00c, c]
                        + w01 * texels[t, s01r, s01c, c]
                        + w10 * texels[t, s10r, s10c, c]
                        + w11 * texels[t, s11r, s11c, c]
                    )
                acc += scale[p, li, c] * val
            out[p, c] = acc
    return out
