"""Numba kernels of the one rasterizer (screen render and UV bake): triangle setup
(near clipping, culling) and the z-buffered scan of image bands.

Conventions
-----------
Camera space is USD's: the camera looks along -Z, +Y up; the depth of a point is
``w = -z``. Screen space is in pixels, x to the right, y *down* (row 0 = top),
pixel centres at ``+0.5``. Screen vertices are snapped to 1/256 pixel, so the
edge functions of an edge shared by two triangles are exact negatives of each
other: no pixel is lost or drawn twice because of rounding along shared edges.

A triangle is clipped against the near plane into at most two sub-triangles;
each sub-vertex carries its barycentric coordinates in the original triangle,
so every fragment reports perspective-correct barycentrics of the *original*
triangle.

The set-up triangles do not depend on the sample offset: ``rasterize`` moves
them by each offset and snaps as it draws, so one setup serves every sub-pixel
frame, and it draws any band of rows (the renderer's working set is one band).

Determinism: ``rasterize`` runs bands of BAND_ROWS rows (times the sample offsets)
in parallel, each band visiting the triangles that may reach it in their fixed
order and keeping a fragment only if it is strictly nearer (larger ``1/w``) than
what the band holds: depth ties go to the lower triangle index whatever the
thread count or the rows asked for. Triangle setup and corner interpolation run
serially: they take tens of milliseconds for 200k triangles or a 1024x1024
frame, less than a second thread costs on a loaded machine, and a parallel loop
costs seconds of compilation on the first run.

Tie rule: a pixel centre on an edge (edge function 0) is inside the triangle,
so a centre on an edge shared by two triangles is drawn by both, and the depth
test keeps the first of them. A triangle at constant depth (all three ``w``
equal) takes ``1 / w`` exactly rather than the rounded sum of its perspective
weights, so fragments of equal depth tie exactly and the lower index wins. The
UV bake draws its layout with every vertex at depth 1 through the same scan:
overlapping UV triangles go to the lower index too.
"""

from __future__ import annotations

import numpy as np

from ..jit import njit, prange

#: Sub-pixel snapping of screen vertices (1/256 pixel, as GPUs do).
SUBPIXEL = 256.0
#: Rows per parallel band.
BAND_ROWS = 8


@njit(cache=True)
def _clip_near(cam, near, out_pos, out_bary):
    """Clip one triangle (3, 3) camera space against w >= near.

    Writes the polygon (<= 4 vertices) into ``out_pos`` (4, 3) and ``out_bary``
    (4, 3); returns its vertex count (0 if fully clipped).
    """
    n = 0
    for i in range(3):
        j = (i + 1) % 3
        wi = -cam[i, 2]
        wj = -cam[j, 2]
        if wi >= near:
            for c in range(3):
                out_pos[n, c] = cam[i, c]
                out_bary[n, c] = 1.0 if c == i else 0.0
            n += 1
        if (wi >= near) != (wj >= near):
            t = (near - wi) / (wj - wi)
            for c in range(3):
                out_pos[n, c] = cam[i, c] + t * (cam[j, c] - cam[i, c])
                bi = 1.0 if c == i else 0.0
                bj = 1.0 if c == j else 0.0
                out_bary[n, c] = bi + t * (bj - bi)
            n += 1
    return n


@njit(cache=True)
def setup_triangles(cam, width, height, fx, fy, near, cull):
    """Project, cull and clip every triangle (once for every sample offset).

    Parameters
    ----------
    cam : (T, 3, 3) float64 camera-space corner positions
    width, height : image size in pixels
    fx, fy : focal scales (``x_ndc = fx * x / w``)
    near : near clipping distance
    cull : +1 keep counter-clockwise (as seen) faces, -1 clockwise ones, 0 keep all

    Returns
    -------
    screen : (T, 2, 3, 3) float64, per sub-triangle and vertex ``(x, y, w)``, x and y
        not snapped yet (:func:`rasterize` moves them by the sample offset and snaps)
    bary : (T, 2, 3, 3) float64, per sub-vertex its barycentrics in the triangle
    count : (T,) int64 number of sub-triangles (0 = culled or clipped away)
    """
    n = cam.shape[0]
    screen = np.zeros((n, 2, 3, 3))
    bary = np.zeros((n, 2, 3, 3))
    count = np.zeros(n, np.int64)
    for t in range(n):
        p = cam[t]
        if cull != 0:
            ax, ay, az = p[1, 0] - p[0, 0], p[1, 1] - p[0, 1], p[1, 2] - p[0, 2]
            bx, by, bz = p[2, 0] - p[0, 0], p[2, 1] - p[0, 1], p[2, 2] - p[0, 2]
            nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
            facing = -(nx * p[0, 0] + ny * p[0, 1] + nz * p[0, 2])  # n . (eye - p0)
            if facing * cull <= 0.0:
                continue
        poly = np.empty((4, 3))
        pbary = np.empty((4, 3))
        m = _clip_near(p, near, poly, pbary)
        if m < 3:
            continue
        sx = np.empty(4)
        sy = np.empty(4)
        for i in range(m):
            w = -poly[i, 2]
            sx[i] = (0.5 + 0.5 * fx * poly[i, 0] / w) * width
            sy[i] = (0.5 - 0.5 * fy * poly[i, 1] / w) * height
        k = 0
        for f in range(1, m - 1):
            for v, src in enumerate((0, f, f + 1)):
                screen[t, k, v, 0] = sx[src]
                screen[t, k, v, 1] = sy[src]
                screen[t, k, v, 2] = -poly[src, 2]
                for c in range(3):
                    bary[t, k, v, c] = pbary[src, c]
            k += 1
        count[t] = k
    return screen, bary, count


@njit(cache=True)
def _edge(ax, ay, bx, by, px, py):
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


@njit(cache=True)
def _snap(screen, tri, k, dx, dy, s):
    """Sub-triangle ``k`` of triangle ``tri`` moved by ``-(dx, dy)`` (the pixels are
    sampled at centre + offset) and snapped to 1 / SUBPIXEL, into ``s`` (3, 3) ``(x, y, w)``."""
    for v in range(3):
        s[v, 0] = np.round((screen[tri, k, v, 0] - dx) * SUBPIXEL) / SUBPIXEL
        s[v, 1] = np.round((screen[tri, k, v, 1] - dy) * SUBPIXEL) / SUBPIXEL
        s[v, 2] = screen[tri, k, v, 2]


@njit(cache=True)
def _scan(s, tb, tri, far_inv, row0, row1, base, width, face, out_bary, inv_w):
    """Draw the snapped sub-triangle ``s`` (3, 3) of triangle ``tri``, its corners'
    barycentrics ``tb`` (3, 3), into image rows [row0, row1), held at ``y - base``."""
    ax, ay, aw = s[0, 0], s[0, 1], s[0, 2]
    bx, by, bw = s[1, 0], s[1, 1], s[1, 2]
    cx, cy, cw = s[2, 0], s[2, 1], s[2, 2]
    i1, i2 = 1, 2
    area = _edge(ax, ay, bx, by, cx, cy)
    if area == 0.0:
        return
    if area < 0.0:  # make the winding positive for the edge tests
        bx, by, bw, cx, cy, cw = cx, cy, cw, bx, by, bw
        i1, i2 = 2, 1
        area = -area
    flat = aw == bw and bw == cw  # constant depth: 1 / w is exact, so depth ties are exact
    x0 = max(int(np.floor(min(ax, bx, cx) - 0.5)), 0)
    x1 = min(int(np.ceil(max(ax, bx, cx) - 0.5)), width - 1)
    y0 = max(int(np.floor(min(ay, by, cy) - 0.5)), row0)
    y1 = min(int(np.ceil(max(ay, by, cy) - 0.5)), row1 - 1)
    for y in range(y0, y1 + 1):
        py = y + 0.5
        r = y - base
        for x in range(x0, x1 + 1):
            px = x + 0.5
            e0 = _edge(bx, by, cx, cy, px, py)
            e1 = _edge(cx, cy, ax, ay, px, py)
            e2 = _edge(ax, ay, bx, by, px, py)
            if e0 < 0.0 or e1 < 0.0 or e2 < 0.0:
                continue
            q0 = e0 / (area * aw)
            q1 = e1 / (area * bw)
            q2 = e2 / (area * cw)
            iw = 1.0 / aw if flat else q0 + q1 + q2
            if iw <= inv_w[r, x] or iw < far_inv:
                continue
            inv_w[r, x] = iw
            face[r, x] = tri
            for c in range(3):
                out_bary[r, x, c] = (q0 * tb[0, c] + q1 * tb[i1, c] + q2 * tb[i2, c]) / iw


@njit(cache=True)
def _bins(screen, count, row0, row1):
    """The triangles that may reach each band of BAND_ROWS rows of [row0, row1) at any
    sample offset (|offset| < 1 pixel), in index order: (n_bins + 1,) int64 starts into
    (k,) int64 triangle indices. A triangle's unsnapped rows are widened by 2 on each
    side, more than an offset and the snapping move them; a triangle whose rows are
    not finite is listed in every band (its scan decides)."""
    n = screen.shape[0]
    n_bins = (row1 - row0 + BAND_ROWS - 1) // BAND_ROWS
    first = np.zeros(n, np.int64)
    last = np.full(n, -1, np.int64)
    starts = np.zeros(n_bins + 1, np.int64)
    for t in range(n):
        if count[t] == 0:
            continue
        lo, hi = np.inf, -np.inf
        for k in range(count[t]):
            for v in range(3):
                lo = min(lo, screen[t, k, v, 1])
                hi = max(hi, screen[t, k, v, 1])
        if not (np.isfinite(lo) and np.isfinite(hi)):
            first[t], last[t] = 0, n_bins - 1
        elif hi + 2.0 >= row0 and lo - 2.0 < row1:
            first[t] = (int(np.floor(max(lo - 2.0, row0))) - row0) // BAND_ROWS
            last[t] = (int(np.ceil(min(hi + 2.0, row1 - 1))) - row0) // BAND_ROWS
        for b in range(first[t], last[t] + 1):
            starts[b + 1] += 1
    for b in range(n_bins):
        starts[b + 1] += starts[b]
    fill = starts[:-1].copy()
    tris = np.empty(starts[n_bins], np.int64)
    for t in range(n):
        for b in range(first[t], last[t] + 1):
            tris[fill[b]] = t
            fill[b] += 1
    return starts, tris


@njit(cache=True, parallel=True)
def rasterize(screen, bary, count, offsets, row0, row1, width, far):
    """Z-buffered rasterization of set-up triangles (:func:`setup_triangles`), image rows
    [row0, row1) at each sample offset.

    Parameters
    ----------
    offsets : (N, 2) float64 ``(dx, dy)``, each |.| < 1, where in each pixel to sample,
        from its centre, in pixels (x right, y down)

    Returns (R = row1 - row0)
    -------
    face : (N, R, width) int32, triangle index per pixel, -1 = background
    out_bary : (N, R, width, 3) float64 perspective-correct barycentrics
    inv_w : (N, R, width) float64, 1 / depth (0 = background)

    A pixel's values do not depend on the rows asked for with it: any band of a
    frame is those rows of the whole frame, bit for bit.
    """
    n_off = offsets.shape[0]
    rows = row1 - row0
    face = np.full((n_off, rows, width), -1, np.int32)
    out_bary = np.zeros((n_off, rows, width, 3))
    inv_w = np.zeros((n_off, rows, width))
    starts, tris = _bins(screen, count, row0, row1)
    n_bins = starts.shape[0] - 1
    far_inv = 1.0 / far
    for item in prange(n_bins * n_off):
        b, o = np.int64(item) // n_off, np.int64(item) % n_off
        lo = row0 + b * BAND_ROWS
        hi = min(lo + BAND_ROWS, row1)
        dx, dy = offsets[o, 0], offsets[o, 1]
        s = np.empty((3, 3))
        for e in range(starts[b], starts[b + 1]):
            t = tris[e]
            for k in range(count[t]):
                _snap(screen, t, k, dx, dy, s)
                _scan(
                    s, bary[t, k], t, far_inv, lo, hi, row0, width, face[o], out_bary[o], inv_w[o]
                )
    return face, out_bary, inv_w


@njit(cache=True)
def interpolate_corners(corner, face, bary):
    """Per-corner values (T, 3, D) at pixels: (m, D) = sum_k bary[:, k] * corner[face, k]."""
    m = face.shape[0]
    d = corner.shape[2]
    out = np.zeros((m, d))
    for q in range(m):
        f = face[q]
        for c in range(d):
            out[q, c] = (
                bary[q, 0] * corner[f, 0, c]
                + bary[q, 1] * corner[f, 1, c]
                + bary[q, 2] * corner[f, 2, c]
            )
    return out
