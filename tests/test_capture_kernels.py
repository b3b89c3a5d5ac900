"""The capture's numba kernels against plain-Python references on tiny cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hdt_pipeline.capture import _kernels
from hdt_pipeline.capture.render import normals_from_height
from hdt_pipeline.grids import to_vector

N = 7


def ref_sample(img, x, y):
    n = img.shape[0]
    x0, y0 = math.floor(x), math.floor(y)
    ax, ay = x - x0, y - y0
    total = 0.0
    for dy, wy in ((0, 1 - ay), (1, ay)):
        for dx, wx in ((0, 1 - ax), (1, ax)):
            total += wy * wx * float(img[(y0 + dy) % n, (x0 + dx) % n])
    return total


def ref_view_maps(height, normal, albedo, view, z_ref):
    """Ray march with the same step rule, written as plainly as possible."""
    n = height.shape[0]
    hmin, hmax = float(height.min()), float(height.max())
    dx, dy = view[0] / view[2], -view[1] / view[2]
    relief = max(hmax - hmin, 1e-6)
    dz = relief / 16.0
    if math.hypot(dx, dy) * dz > 0.25:
        dz = 0.25 / math.hypot(dx, dy)
    steps = math.ceil(relief / dz) + 1
    hit = np.zeros((n, n, 2))
    nrm = np.zeros((n, n, 3))
    alb = np.zeros((n, n, 3))
    for r in range(n):
        for c in range(n):

            def gap(z, r=r, c=c):
                return z - ref_sample(height, c + (z - z_ref) * dx, r + (z - z_ref) * dy)

            z_hit, z_prev, f_prev = hmax, hmax, gap(hmax)
            if f_prev > 0:
                z_hit = hmin
                for k in range(1, steps + 1):
                    z = max(hmax - k * dz, hmin)
                    f = gap(z)
                    if f <= 0:
                        z_hit = z_prev - f_prev * (z_prev - z) / (f_prev - f)
                        break
                    z_prev, f_prev = z, f
            x = (c + (z_hit - z_ref) * dx) % n
            y = (r + (z_hit - z_ref) * dy) % n
            hit[r, c] = x, y
            v = np.array([ref_sample(normal[..., ch], x, y) for ch in range(3)])
            nrm[r, c] = v / np.linalg.norm(v)
            alb[r, c] = [ref_sample(albedo[..., ch], x, y) for ch in range(3)]
    return hit, nrm, alb


def ref_shadow_map(height, light, half_width):
    n = height.shape[0]
    dx, dy = light[0], -light[1]
    rho = math.hypot(dx, dy)
    if rho < 1e-12:
        return np.ones((n, n))
    elevation = math.atan2(light[2], rho)
    lowest = elevation - half_width
    reach = float(n)
    if lowest > 0:
        reach = min(reach, (float(height.max()) - float(height.min())) / math.tan(lowest))
    out = np.zeros((n, n))
    for r in range(n):
        for c in range(n):
            slopes = [
                (ref_sample(height, c + s * dx / rho, r + s * dy / rho) - float(height[r, c])) / s
                for s in 0.5 * np.arange(1, math.ceil(reach / 0.5) + 1)
            ]
            horizon = math.atan(max(slopes)) if slopes else -math.pi / 2
            t = min(max((elevation - horizon + half_width) / (2 * half_width), 0.0), 1.0)
            out[r, c] = t * t * (3 - 2 * t)
    return out


def ref_radiance(n, v, l, rho, lit, alpha, f0, fill):
    """The reflectance model as written in the docstring of ``_kernels.shade``."""
    nl = float(n @ l)
    out = fill * rho / math.pi * max(l[2], 0.0)
    if nl <= 0 or lit <= 0:
        return out
    nv = max(float(n @ v), 1e-4)
    h = (v + l) / np.linalg.norm(v + l)
    nh, vh = max(float(n @ h), 0.0), max(float(v @ h), 0.0)
    a2 = alpha * alpha
    d = a2 / (math.pi * (nh * nh * (a2 - 1) + 1) ** 2)

    def g1(x):
        return 2 * x / (x + math.sqrt(a2 + (1 - a2) * x * x))

    f = f0 + (1 - f0) * (1 - vh) ** 5
    spec = d * g1(nl) * g1(nv) * f / (4 * nl * nv)
    return out + (rho / math.pi + spec) * nl * lit


@pytest.fixture
def surface(rng):
    height = rng.uniform(0.0, 2.5, (N, N)).astype(np.float32)
    albedo = rng.uniform(0.05, 0.9, (N, N, 3)).astype(np.float32)
    return height, normals_from_height(height), albedo


def test_sample_matches_reference(surface, rng):
    height = surface[0]
    for x, y in rng.uniform(-10, 10, (20, 2)):
        assert _kernels.sample(height, x, y) == pytest.approx(ref_sample(height, x, y), abs=1e-5)


@pytest.mark.parametrize("theta_deg, phi_deg", [(0, 0), (35, 20), (70, 200), (80, 300)])
def test_view_maps_match_reference(surface, theta_deg, phi_deg):
    height, normal, albedo = surface
    view = to_vector(np.radians(theta_deg), np.radians(phi_deg))
    z_ref = float(height.mean())
    hit = np.empty((2, N, N, 2), np.float32)
    nrm = np.empty((2, N, N, 3), np.float32)
    alb = np.empty((2, N, N, 3), np.float32)
    straight_down = to_vector(0.0, 0.0)
    _kernels.view_maps(
        height, normal, albedo, np.stack([straight_down, view]), z_ref, hit, nrm, alb
    )
    rows, cols = np.mgrid[0:N, 0:N]
    np.testing.assert_allclose(hit[0, ..., 0], cols, atol=1e-5)  # every pixel sees its texel
    np.testing.assert_allclose(hit[0, ..., 1], rows, atol=1e-5)
    hit, nrm, alb = hit[1], nrm[1], alb[1]
    r_hit, r_nrm, r_alb = ref_view_maps(height, normal, albedo, view, z_ref)
    # compare positions on the torus
    d = (hit - r_hit + N / 2) % N - N / 2
    np.testing.assert_allclose(d, 0.0, atol=1e-4)
    np.testing.assert_allclose(nrm, r_nrm, atol=1e-4)
    np.testing.assert_allclose(alb, r_alb, atol=1e-4)


@pytest.mark.parametrize("theta_deg, phi_deg", [(0, 0), (40, 0), (75, 130), (85, 250)])
def test_shadow_map_matches_reference(surface, theta_deg, phi_deg):
    height = surface[0]
    light = to_vector(np.radians(theta_deg), np.radians(phi_deg))
    out = np.empty((1, N, N), np.float32)
    _kernels.shadow_maps(height, light[None], np.radians(1.5), out)
    out = out[0]
    np.testing.assert_allclose(out, ref_shadow_map(height, light, np.radians(1.5)), atol=1e-5)
    if theta_deg >= 75:
        assert out.min() < 0.5  # a rough surface at grazing light has shadowed texels


def test_shade_matches_reference(surface, rng):
    height, normal, albedo = surface
    views = np.radians([[0, 0], [60, 45], [30, 250]])
    lights = np.radians([[0, 0], [50, 180], [80, 10]])
    hit = np.empty((3, N, N, 2), np.float32)
    nrm = np.empty((3, N, N, 3), np.float32)
    alb = np.empty((3, N, N, 3), np.float32)
    shadow = np.empty((3, N, N), np.float32)
    vvec = to_vector(views[:, 0], views[:, 1])
    lvec = to_vector(lights[:, 0], lights[:, 1])
    _kernels.view_maps(height, normal, albedo, vvec, 1.0, hit, nrm, alb)
    _kernels.shadow_maps(height, lvec, np.radians(2.0), shadow)
    vslot = np.array([0, 1, 2, 1, 2], np.int64)
    lslot = np.array([0, 1, 2, 2, 0], np.int64)
    out = np.empty((5, N, N, 3), np.float32)
    alpha, f0, fill = 0.4, 0.05, 0.1
    _kernels.shade(
        vslot, lslot, vvec[vslot], lvec[lslot], hit, nrm, alb, shadow, alpha, f0, fill, out
    )
    for i in range(5):
        vs, ls = vslot[i], lslot[i]
        for r in range(N):
            for c in range(N):
                lit = ref_sample(shadow[ls], *hit[vs, r, c])
                n = nrm[vs, r, c].astype(np.float64)
                for ch in range(3):
                    want = ref_radiance(
                        n, vvec[vs], lvec[ls], float(alb[vs, r, c, ch]), lit, alpha, f0, fill
                    )
                    assert out[i, r, c, ch] == pytest.approx(want, rel=1e-4, abs=1e-6)
