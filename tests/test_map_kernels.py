"""Mapping kernels against plain-loop float64 references: angles, normals, tangents, raster."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hdt_pipeline.grids import to_vector
from hdt_pipeline.mapping.angles import surface_angles
from hdt_pipeline.mapping.tangents import tangent_frames, vertex_normals
from hdt_pipeline.mapping.unwrap import weld_wedges


# --------------------------------------------------------------------------- references
def ref_angles(n, t, sign, d):
    """Plain float64 theta, phi, below of one direction d at normal n, tangent t."""
    nl = math.sqrt(sum(x * x for x in n))
    dl = math.sqrt(sum(x * x for x in d))
    if dl == 0.0:
        return 0.0, 0.0, False
    n = [x / nl for x in n]
    dn = [x / dl for x in d]
    c = sum(a * b for a, b in zip(n, dn, strict=True))
    below = c < 0.0
    theta = math.pi / 2 if below else math.acos(max(-1.0, min(1.0, c)))
    b = [
        sign * (n[1] * t[2] - n[2] * t[1]),
        sign * (n[2] * t[0] - n[0] * t[2]),
        sign * (n[0] * t[1] - n[1] * t[0]),
    ]
    x = sum(p * q for p, q in zip(dn, t, strict=True))
    y = sum(p * q for p, q in zip(dn, b, strict=True))
    if math.hypot(x, y) < 1e-12:
        return theta, 0.0, below
    return theta, math.atan2(y, x) % (2 * math.pi), below


def random_frames(rng, k):
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = np.cross(n, rng.normal(size=(k, 3)))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    sign = np.where(rng.random(k) < 0.5, -1.0, 1.0)
    return n, t, sign


def adversarial_directions(rng, n, t, sign):
    """Directions relative to each frame: parallel, antiparallel, grazing, tiny, huge."""
    b = sign[:, None] * np.cross(n, t)
    k = n.shape[0]
    kinds = []
    kinds.append(n.copy())  # parallel
    kinds.append(-n)  # antiparallel
    kinds.append(n * 1e-300)  # near-zero length, parallel
    kinds.append(np.zeros_like(n))  # zero length
    g = rng.uniform(0, 2 * np.pi, size=(k, 1))
    tangential = np.cos(g) * t + np.sin(g) * b
    kinds.append(tangential)  # exactly grazing
    kinds.append(tangential + 1e-7 * n)  # just above the horizon
    kinds.append(tangential - 1e-7 * n)  # just below
    kinds.append(1e6 * (n + rng.normal(size=(k, 3))))  # non-unit, large
    kinds.append(1e-6 * (n + rng.normal(size=(k, 3))))  # non-unit, small
    kinds.append(n + 1e-9 * tangential)  # nearly parallel (phi ill-defined)
    return kinds


def run_kernel(n, t, sign, d):
    k = n.shape[0]
    a = surface_angles(n, t, sign, np.arange(k), d)
    return a.theta, a.phi, a.below


def phi_error(a, b):
    d = np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64)) % (2 * np.pi)
    return np.minimum(d, 2 * np.pi - d)


# --------------------------------------------------------------------------- angle kernel
def test_angles_random_match_float64_reference(rng):
    k = 3000
    n, t, sign = random_frames(rng, k)
    d = rng.normal(size=(k, 3)) * rng.uniform(0.01, 100, size=(k, 1))
    theta, phi, below = run_kernel(n, t, sign, d)
    assert theta.dtype == np.float32 and phi.dtype == np.float32
    ref = np.array([ref_angles(n[i], t[i], sign[i], d[i]) for i in range(k)])
    assert not np.isnan(theta).any() and not np.isnan(phi).any()
    np.testing.assert_array_equal(below, ref[:, 2].astype(bool))
    assert np.max(np.abs(theta - ref[:, 0])) < 1e-5
    assert np.max(phi_error(phi, ref[:, 1])) < 1e-5
    assert (phi >= 0).all() and (phi < 2 * np.pi).all()
    assert 0.3 < below.mean() < 0.7  # both sides of the horizon were exercised


def test_angles_adversarial_no_nan_and_conventions(rng):
    k = 400
    n, t, sign = random_frames(rng, k)
    kinds = adversarial_directions(rng, n, t, sign)
    worst_theta = worst_phi = 0.0
    for idx, d in enumerate(kinds):
        theta, phi, below = run_kernel(n * rng.uniform(0.5, 3.0, (k, 1)), t, sign, d)
        assert np.isfinite(theta).all() and np.isfinite(phi).all(), idx
        assert (phi >= 0).all() and (phi < 2 * np.pi).all(), idx
        assert (theta >= 0).all() and (theta <= np.float32(np.pi / 2)).all(), idx
        ref = np.array([ref_angles(n[i], t[i], sign[i], d[i]) for i in range(k)])
        worst_theta = max(worst_theta, float(np.max(np.abs(theta - ref[:, 0]))))
        if idx not in (9,):  # nearly parallel: phi is ill-conditioned, only finiteness counts
            worst_phi = max(worst_phi, float(np.max(phi_error(phi, ref[:, 1]))))
    assert worst_theta < 1e-5
    assert worst_phi < 1e-5
    # parallel -> theta 0, phi 0; antiparallel -> clamped to pi/2, flagged, phi 0
    theta, phi, below = run_kernel(n, t, sign, kinds[0])
    assert np.all(theta < 1e-6) and np.all(phi == 0) and not below.any()
    theta, phi, below = run_kernel(n, t, sign, kinds[1])
    assert np.all(theta == np.float32(np.pi / 2)) and np.all(phi == 0) and below.all()
    theta, phi, below = run_kernel(n, t, sign, kinds[3])
    assert np.all(theta == 0) and np.all(phi == 0) and not below.any()
    # just below the horizon is flagged and clamped; just above is not flagged
    assert run_kernel(n, t, sign, kinds[6])[2].all()
    assert not run_kernel(n, t, sign, kinds[5])[2].any()


def test_angles_agree_with_grid_convention(rng):
    """A direction built with grids.to_vector in the frame (T, sign*NxT, N) comes back."""
    k = 500
    n, t, sign = random_frames(rng, k)
    b = sign[:, None] * np.cross(n, t)
    th = rng.uniform(0.01, np.pi / 2 - 0.01, k)
    ph = rng.uniform(0, 2 * np.pi, k)
    local = to_vector(th, ph)
    d = local[:, :1] * t + local[:, 1:2] * b + local[:, 2:] * n
    theta, phi, _ = run_kernel(n, t, sign, d)
    assert np.max(np.abs(theta - th)) < 1e-5
    assert np.max(phi_error(phi, ph)) < 1e-5


# --------------------------------------------------------------------------- normals, tangents
def ref_normals(points, faces):
    acc = [[0.0, 0.0, 0.0] for _ in range(len(points))]
    for a, b, c in faces:
        e1 = [points[b][i] - points[a][i] for i in range(3)]
        e2 = [points[c][i] - points[a][i] for i in range(3)]
        cr = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ]
        for v in (a, b, c):
            for i in range(3):
                acc[v][i] += cr[i]
    out = []
    for v in acc:
        length = math.sqrt(sum(x * x for x in v))
        out.append([x / length for x in v] if length > 0 else [0.0, 1.0, 0.0])
    return np.array(out)


def ref_tangents(points, faces, corner_wedge, st, normals_w):
    """Loop version of accumulate_uv_gradients + orthonormal_tangents (non-degenerate case)."""
    n_w = len(st)
    tacc = np.zeros((n_w, 3))
    bacc = np.zeros((n_w, 3))
    for f, (a, b, c) in enumerate(faces):
        w = corner_wedge[3 * f : 3 * f + 3]
        e1, e2 = points[b] - points[a], points[c] - points[a]
        du1, dv1 = st[w[1]] - st[w[0]]
        du2, dv2 = st[w[2]] - st[w[0]]
        det = du1 * dv2 - du2 * dv1
        if abs(det) < 1e-14:
            continue
        tt = (e1 * dv2 - e2 * dv1) / det
        bb = (e2 * du1 - e1 * du2) / det
        area = 0.5 * np.linalg.norm(np.cross(e1, e2))
        for k in w:
            tacc[k] += tt / np.linalg.norm(tt) * area
            bacc[k] += bb / np.linalg.norm(bb) * area
    tangents = np.zeros((n_w, 3))
    signs = np.ones(n_w)
    for k in range(n_w):
        nn = normals_w[k]
        tt = tacc[k] - nn * np.dot(nn, tacc[k])
        tangents[k] = tt / np.linalg.norm(tt)
        signs[k] = 1.0 if np.dot(np.cross(nn, tangents[k]), bacc[k]) >= 0 else -1.0
    return tangents, signs


def bumpy_grid(rng, n=12, mirror=False):
    u = np.linspace(0, 1, n + 1)
    x, y = np.meshgrid(u, u, indexing="ij")
    z = 0.1 * np.sin(3 * x) * np.cos(2 * y) + 0.01 * rng.random(x.shape)
    points = np.stack([x.ravel(), y.ravel(), z.ravel()], 1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = (
        idx[:-1, :-1].ravel(),
        idx[1:, :-1].ravel(),
        idx[1:, 1:].ravel(),
        idx[:-1, 1:].ravel(),
    )
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    uv = points[:, :2].copy()
    if mirror:
        uv[:, 0] = 1.0 - uv[:, 0]
    return points, faces, uv[faces.ravel()]


@pytest.mark.parametrize("mirror", [False, True])
def test_normals_and_tangents_match_reference(rng, mirror):
    points, faces, corner_uv = bumpy_grid(rng, mirror=mirror)
    st, wv, cw = weld_wedges(faces, corner_uv)
    normals = vertex_normals(points, faces)
    np.testing.assert_allclose(normals, ref_normals(points.tolist(), faces.tolist()), atol=1e-12)
    frames = tangent_frames(points, faces, normals, st, wv, cw)
    t_ref, s_ref = ref_tangents(points, faces, cw, st, normals[wv])
    np.testing.assert_allclose(frames.tangents, t_ref, atol=1e-10)
    np.testing.assert_array_equal(frames.signs, s_ref)
    assert np.all(frames.signs == (-1.0 if mirror else 1.0))
    # orthonormal to the normal, and along +s (mirror: +s is -x)
    assert np.max(np.abs(np.sum(frames.tangents * normals[wv], axis=1))) < 1e-12
    assert np.all(frames.tangents[:, 0] * (-1 if mirror else 1) > 0.5)


def test_degenerate_uv_triangles_give_finite_frames(rng):
    points, faces, corner_uv = bumpy_grid(rng, n=6)
    corner_uv = corner_uv.copy()
    corner_uv[:9] = 0.25  # three faces collapsed to one UV point
    corner_uv[9:12, 1] = 0.5  # one face collapsed to a UV line
    st, wv, cw = weld_wedges(faces, corner_uv)
    normals = vertex_normals(points, faces)
    frames = tangent_frames(points, faces, normals, st, wv, cw)
    assert frames.degenerate_uv_faces == 4
    assert np.isfinite(frames.tangents).all() and np.isfinite(frames.signs).all()
    np.testing.assert_allclose(np.linalg.norm(frames.tangents, axis=1), 1.0, atol=1e-12)
    # everything collapsed: every wedge falls back to some perpendicular, no NaN
    flat = np.zeros_like(corner_uv)
    st, wv, cw = weld_wedges(faces, flat)
    frames = tangent_frames(points, faces, normals, st, wv, cw)
    assert frames.degenerate_uv_faces == faces.shape[0]
    assert frames.fallback_wedges == st.shape[0]
    assert np.isfinite(frames.tangents).all()
    assert np.max(np.abs(np.sum(frames.tangents * normals[wv], axis=1))) < 1e-12
    a = surface_angles(normals, frames.tangents, frames.signs, wv, np.ones_like(points))
    assert np.isfinite(a.phi).all() and np.isfinite(a.theta).all()
