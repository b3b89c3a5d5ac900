"""Numba kernels of the mapping stage (float64 inside, no float16 anywhere).

Every kernel runs serially in element order (the angle kernels take a few
milliseconds for 100k vertices, so threads would buy nothing), so results
are the same bit for bit at any thread count. Plain-loop references live
in ``tests/test_map_kernels.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi
#: |D| below this (relative to nothing: D is in world units) is "no direction".
TINY_LENGTH = 1e-30
#: projection length / |D| below this counts as D parallel to N (phi = 0).
PARALLEL_EPS = 1e-12


@njit(cache=True)
def vertex_normals(points, faces):
    """Area-weighted vertex normals: (V, 3) float64 unit (0, 1, 0 where undefined)."""
    n_v = points.shape[0]
    acc = np.zeros((n_v, 3))
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        e1 = points[b] - points[a]
        e2 = points[c] - points[a]
        nx = e1[1] * e2[2] - e1[2] * e2[1]
        ny = e1[2] * e2[0] - e1[0] * e2[2]
        nz = e1[0] * e2[1] - e1[1] * e2[0]
        for v in (a, b, c):
            acc[v, 0] += nx
            acc[v, 1] += ny
            acc[v, 2] += nz
    for v in range(n_v):
        length = math.sqrt(acc[v, 0] ** 2 + acc[v, 1] ** 2 + acc[v, 2] ** 2)
        if length > 0.0:
            acc[v] /= length
        else:
            acc[v, 0], acc[v, 1], acc[v, 2] = 0.0, 1.0, 0.0
    return acc


@njit(cache=True)
def accumulate_uv_gradients(points, faces, corner_wedge, st, n_wedges):
    """Sum per wedge of the faces' dP/ds and dP/dt, weighted by the face's world area.

    Returns
    -------
    t_acc, b_acc : (n_wedges, 3) float64 (unnormalised)
    degenerate : int, faces whose UV triangle has no area (they add nothing)
    """
    t_acc = np.zeros((n_wedges, 3))
    b_acc = np.zeros((n_wedges, 3))
    degenerate = 0
    for f in range(faces.shape[0]):
        w0, w1, w2 = corner_wedge[3 * f], corner_wedge[3 * f + 1], corner_wedge[3 * f + 2]
        p0, p1, p2 = points[faces[f, 0]], points[faces[f, 1]], points[faces[f, 2]]
        e1 = p1 - p0
        e2 = p2 - p0
        du1, dv1 = st[w1, 0] - st[w0, 0], st[w1, 1] - st[w0, 1]
        du2, dv2 = st[w2, 0] - st[w0, 0], st[w2, 1] - st[w0, 1]
        det = du1 * dv2 - du2 * dv1
        scale = max(abs(du1), abs(dv1), abs(du2), abs(dv2))
        if scale == 0.0 or abs(det) <= 1e-12 * scale * scale:
            degenerate += 1
            continue
        t = (e1 * dv2 - e2 * dv1) / det
        b = (e2 * du1 - e1 * du2) / det
        cx = e1[1] * e2[2] - e1[2] * e2[1]
        cy = e1[2] * e2[0] - e1[0] * e2[2]
        cz = e1[0] * e2[1] - e1[1] * e2[0]
        area = 0.5 * math.sqrt(cx * cx + cy * cy + cz * cz)
        tl = math.sqrt(t[0] ** 2 + t[1] ** 2 + t[2] ** 2)
        bl = math.sqrt(b[0] ** 2 + b[1] ** 2 + b[2] ** 2)
        if tl == 0.0 or bl == 0.0:
            degenerate += 1
            continue
        for w in (w0, w1, w2):
            t_acc[w] += t * (area / tl)
            b_acc[w] += b * (area / bl)
    return t_acc, b_acc, degenerate


@njit(cache=True)
def _any_perpendicular(n):
    """A unit vector perpendicular to unit ``n`` (from the axis least aligned with it)."""
    ax, ay, az = abs(n[0]), abs(n[1]), abs(n[2])
    if ax <= ay and ax <= az:
        # cross(n, x)
        v = np.array([0.0, n[2], -n[1]])
    elif ay <= az:
        v = np.array([-n[2], 0.0, n[0]])
    else:
        v = np.array([n[1], -n[0], 0.0])
    return v / math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)


@njit(cache=True)
def orthonormal_tangents(t_acc, b_acc, wedge_normal):
    """Gram-Schmidt the accumulated s direction against the normal; handedness sign.

    Returns
    -------
    tangents : (W, 3) float64 unit, perpendicular to the normal
    signs : (W,) float64, +1 or -1: bitangent = sign * cross(N, T) points along +t
    fallback : int, wedges without a usable s direction (any perpendicular is used)
    """
    n_w = t_acc.shape[0]
    tangents = np.zeros((n_w, 3))
    signs = np.ones(n_w)
    fallback = 0
    for w in range(n_w):
        n = wedge_normal[w]
        t = t_acc[w] - n * (n[0] * t_acc[w, 0] + n[1] * t_acc[w, 1] + n[2] * t_acc[w, 2])
        tl = math.sqrt(t[0] ** 2 + t[1] ** 2 + t[2] ** 2)
        ref = math.sqrt(t_acc[w, 0] ** 2 + t_acc[w, 1] ** 2 + t_acc[w, 2] ** 2)
        if tl <= 1e-9 * ref or tl == 0.0:
            # no usable s gradient: rotate the t gradient, or take any perpendicular
            b = b_acc[w] - n * (n[0] * b_acc[w, 0] + n[1] * b_acc[w, 1] + n[2] * b_acc[w, 2])
            bl = math.sqrt(b[0] ** 2 + b[1] ** 2 + b[2] ** 2)
            if bl > 0.0:
                b = b / bl
                # T = cross(B, N): then cross(N, T) = B, sign +1
                t = np.array(
                    [
                        b[1] * n[2] - b[2] * n[1],
                        b[2] * n[0] - b[0] * n[2],
                        b[0] * n[1] - b[1] * n[0],
                    ]
                )
            else:
                t = _any_perpendicular(n)
            fallback += 1
            tangents[w] = t
            continue
        t = t / tl
        tangents[w] = t
        cx = n[1] * t[2] - n[2] * t[1]
        cy = n[2] * t[0] - n[0] * t[2]
        cz = n[0] * t[1] - n[1] * t[0]
        if cx * b_acc[w, 0] + cy * b_acc[w, 1] + cz * b_acc[w, 2] < 0.0:
            signs[w] = -1.0
    return tangents, signs, fallback


@njit(cache=True)
def _length(x, y, z):
    """Euclidean length without overflow or underflow of the squares (|v| up to 1e308)."""
    return math.hypot(math.hypot(x, y), z)


@njit(cache=True)
def vertex_theta(normals, dirs):
    """Polar angle of each vertex's direction from its normal.

    Parameters
    ----------
    normals : (V, 3) float, need not be unit
    dirs : (V, 3) float, from the vertex towards the camera or light, need not be unit

    Returns
    -------
    theta : (V,) float32 radians in [0, pi/2]; clamped to pi/2 below the horizon,
        0 for a zero-length direction or normal
    below : (V,) bool, the direction is below the horizon (dot(D, N) < 0)
    """
    n_v = normals.shape[0]
    theta = np.zeros(n_v, dtype=np.float32)
    below = np.zeros(n_v, dtype=np.bool_)
    for v in range(n_v):
        nx, ny, nz = float(normals[v, 0]), float(normals[v, 1]), float(normals[v, 2])
        dx, dy, dz = float(dirs[v, 0]), float(dirs[v, 1]), float(dirs[v, 2])
        nl = _length(nx, ny, nz)
        dl = _length(dx, dy, dz)
        if nl <= TINY_LENGTH or dl <= TINY_LENGTH:
            continue
        c = (nx * dx + ny * dy + nz * dz) / (nl * dl)
        sx = (ny * dz - nz * dy) / (nl * dl)
        sy = (nz * dx - nx * dz) / (nl * dl)
        sz = (nx * dy - ny * dx) / (nl * dl)
        s = math.sqrt(sx * sx + sy * sy + sz * sz)
        if c < 0.0:
            below[v] = True
            theta[v] = np.float32(0.5 * math.pi)
        else:
            theta[v] = np.float32(math.atan2(s, c))
    return theta, below


@njit(cache=True)
def wedge_phi(wedge_vertex, normals, tangents, signs, dirs):
    """Azimuth of each wedge's direction in its tangent frame.

    Frame: x = T, y = sign * cross(N, T), z = N (hdt_pipeline.grids' local
    frame). phi = atan2(D . y, D . x) in [0, 2 pi): the angle of the
    projection of D on the tangent plane from T, counter-clockwise about N.
    (The paper's B = (D x N) x N is minus that projection.) phi = 0 where D is
    parallel or antiparallel to N, or has zero length.

    Parameters
    ----------
    wedge_vertex : (W,) int
    normals : (V, 3) float (normalised here)
    tangents : (W, 3) float, perpendicular to the normal (normalised here)
    signs : (W,) float +1/-1
    dirs : (V, 3) float, per vertex, need not be unit

    Returns
    -------
    (W,) float32 radians in [0, 2 pi)
    """
    n_w = wedge_vertex.shape[0]
    phi = np.zeros(n_w, dtype=np.float32)
    for w in range(n_w):
        v = wedge_vertex[w]
        nx, ny, nz = float(normals[v, 0]), float(normals[v, 1]), float(normals[v, 2])
        tx, ty, tz = float(tangents[w, 0]), float(tangents[w, 1]), float(tangents[w, 2])
        dx, dy, dz = float(dirs[v, 0]), float(dirs[v, 1]), float(dirs[v, 2])
        dl = _length(dx, dy, dz)
        if dl <= TINY_LENGTH:
            continue
        nl = _length(nx, ny, nz)
        tl = _length(tx, ty, tz)
        if nl <= TINY_LENGTH or tl <= TINY_LENGTH:
            continue
        nx, ny, nz = nx / nl, ny / nl, nz / nl
        tx, ty, tz = tx / tl, ty / tl, tz / tl
        sgn = float(signs[w])
        bx = sgn * (ny * tz - nz * ty)
        by = sgn * (nz * tx - nx * tz)
        bz = sgn * (nx * ty - ny * tx)
        x = (dx * tx + dy * ty + dz * tz) / dl
        y = (dx * bx + dy * by + dz * bz) / dl
        if math.sqrt(x * x + y * y) <= PARALLEL_EPS:
            continue
        a = math.atan2(y, x)
        if a < 0.0:
            a += TWO_PI
        out = np.float32(a)
        if out >= np.float32(TWO_PI):
            out = np.float32(0.0)
        phi[w] = out
    return phi
