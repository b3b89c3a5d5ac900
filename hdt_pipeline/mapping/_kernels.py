"""Numba kernels of the mapping stage (float64 inside, no float16 anywhere).

Every kernel runs serially in element order (the angle kernels take a few
milliseconds for 100k vertices, so threads would buy nothing), so results
are the same bit for bit at any thread count. Plain-loop references live
in ``tests/test_map_kernels.py``.

Vectors are handled as their three scalar components, not as small arrays:
numba compiles each array expression and row assignment into loops of its own
(with its shape-mismatch error formatting), seconds of the first run.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit

TWO_PI = 2.0 * math.pi
#: |D| below this (relative to nothing: D is in world units) is "no direction".
TINY_LENGTH = 1e-30
#: projection length / |D| below this counts as D parallel to N (phi = 0).
PARALLEL_EPS = 1e-12


@njit(cache=True)
def _edge(points, a, b):
    """``points[b] - points[a]`` as three scalars (in the points' dtype)."""
    return points[b, 0] - points[a, 0], points[b, 1] - points[a, 1], points[b, 2] - points[a, 2]


@njit(cache=True)
def vertex_normals(points, faces):
    """Area-weighted vertex normals: (V, 3) float64 unit (0, 1, 0 where undefined)."""
    n_v = points.shape[0]
    acc = np.zeros((n_v, 3))
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        e1x, e1y, e1z = _edge(points, a, b)
        e2x, e2y, e2z = _edge(points, a, c)
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        for v in (a, b, c):
            acc[v, 0] += nx
            acc[v, 1] += ny
            acc[v, 2] += nz
    for v in range(n_v):
        length = math.sqrt(acc[v, 0] ** 2 + acc[v, 1] ** 2 + acc[v, 2] ** 2)
        if length > 0.0:
            for k in range(3):
                acc[v, k] /= length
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
        e1x, e1y, e1z = _edge(points, faces[f, 0], faces[f, 1])
        e2x, e2y, e2z = _edge(points, faces[f, 0], faces[f, 2])
        du1, dv1 = st[w1, 0] - st[w0, 0], st[w1, 1] - st[w0, 1]
        du2, dv2 = st[w2, 0] - st[w0, 0], st[w2, 1] - st[w0, 1]
        det = du1 * dv2 - du2 * dv1
        scale = max(abs(du1), abs(dv1), abs(du2), abs(dv2))
        if scale == 0.0 or abs(det) <= 1e-12 * scale * scale:
            degenerate += 1
            continue
        tx, ty, tz = (
            (e1x * dv2 - e2x * dv1) / det,
            (e1y * dv2 - e2y * dv1) / det,
            (e1z * dv2 - e2z * dv1) / det,
        )
        bx, by, bz = (
            (e2x * du1 - e1x * du2) / det,
            (e2y * du1 - e1y * du2) / det,
            (e2z * du1 - e1z * du2) / det,
        )
        cx = e1y * e2z - e1z * e2y
        cy = e1z * e2x - e1x * e2z
        cz = e1x * e2y - e1y * e2x
        area = 0.5 * math.sqrt(cx * cx + cy * cy + cz * cz)
        tl = math.sqrt(tx**2 + ty**2 + tz**2)
        bl = math.sqrt(bx**2 + by**2 + bz**2)
        if tl == 0.0 or bl == 0.0:
            degenerate += 1
            continue
        ts = area / tl
        bs = area / bl
        for w in (w0, w1, w2):
            t_acc[w, 0] += tx * ts
            t_acc[w, 1] += ty * ts
            t_acc[w, 2] += tz * ts
            b_acc[w, 0] += bx * bs
            b_acc[w, 1] += by * bs
            b_acc[w, 2] += bz * bs
    return t_acc, b_acc, degenerate


@njit(cache=True)
def _any_perpendicular(nx, ny, nz):
    """Unit vector (3 scalars) perpendicular to unit ``n``, from the axis least aligned with it."""
    ax, ay, az = abs(nx), abs(ny), abs(nz)
    if ax <= ay and ax <= az:
        # cross(n, x)
        vx, vy, vz = 0.0, nz, -ny
    elif ay <= az:
        vx, vy, vz = -nz, 0.0, nx
    else:
        vx, vy, vz = ny, -nx, 0.0
    length = math.sqrt(vx**2 + vy**2 + vz**2)
    return vx / length, vy / length, vz / length


@njit(cache=True)
def _along(acc, w, nx, ny, nz):
    """``acc[w] - n (n . acc[w])`` as three scalars: acc[w] made perpendicular to unit n."""
    d = nx * acc[w, 0] + ny * acc[w, 1] + nz * acc[w, 2]
    return acc[w, 0] - nx * d, acc[w, 1] - ny * d, acc[w, 2] - nz * d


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
        nx, ny, nz = wedge_normal[w, 0], wedge_normal[w, 1], wedge_normal[w, 2]
        tx, ty, tz = _along(t_acc, w, nx, ny, nz)
        tl = math.sqrt(tx**2 + ty**2 + tz**2)
        ref = math.sqrt(t_acc[w, 0] ** 2 + t_acc[w, 1] ** 2 + t_acc[w, 2] ** 2)
        if tl <= 1e-9 * ref or tl == 0.0:
            # no usable s gradient: rotate the t gradient, or take any perpendicular
            bx, by, bz = _along(b_acc, w, nx, ny, nz)
            bl = math.sqrt(bx**2 + by**2 + bz**2)
            if bl > 0.0:
                bx, by, bz = bx / bl, by / bl, bz / bl
                # T = cross(B, N): then cross(N, T) = B, sign +1
                tx, ty, tz = by * nz - bz * ny, bz * nx - bx * nz, bx * ny - by * nx
            else:
                tx, ty, tz = _any_perpendicular(nx, ny, nz)
            fallback += 1
        else:
            tx, ty, tz = tx / tl, ty / tl, tz / tl
            cx = ny * tz - nz * ty
            cy = nz * tx - nx * tz
            cz = nx * ty - ny * tx
            if cx * b_acc[w, 0] + cy * b_acc[w, 1] + cz * b_acc[w, 2] < 0.0:
                signs[w] = -1.0
        tangents[w, 0] = tx
        tangents[w, 1] = ty
        tangents[w, 2] = tz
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
