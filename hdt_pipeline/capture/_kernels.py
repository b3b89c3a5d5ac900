"""Numba kernels of the procedural capture (float32 in and out, float64 inside).

Pixel space: ``x`` is the column, ``y`` the row, texel centres at integers,
periodic with the image size. A direction ``(dx, dy, dz)`` of the surface frame
(``x`` = u, ``y`` = v up the image, ``z`` = normal) moves by ``(dx, -dy)`` in
pixel space. Heights are in pixels.

Every kernel writes each output element from its own inputs only (``prange``
over independent rows), so results do not depend on the thread count.
"""

from __future__ import annotations

import math

from ..jit import njit, prange


@njit(cache=True, inline="always")
def _taps(x, y, n):
    """Periodic bilinear taps of a point: rows r0, r1, columns c0, c1 and weights ax, ay."""
    fx = math.floor(x)
    fy = math.floor(y)
    c0 = int(fx) % n
    r0 = int(fy) % n
    return r0, (r0 + 1) % n, c0, (c0 + 1) % n, x - fx, y - fy


@njit(cache=True, inline="always")
def _lerp2(img, r0, r1, c0, c1, ax, ay):
    top = (1.0 - ax) * img[r0, c0] + ax * img[r0, c1]
    bottom = (1.0 - ax) * img[r1, c0] + ax * img[r1, c1]
    return (1.0 - ay) * top + ay * bottom


@njit(cache=True)
def sample(img, x, y):
    """Periodic bilinear sample of a (N, N) array at pixel position (x, y)."""
    r0, r1, c0, c1, ax, ay = _taps(x, y, img.shape[0])
    return _lerp2(img, r0, r1, c0, c1, ax, ay)


@njit(cache=True)
def _relief(height):
    """(lowest, highest) of a finite (N, N) height field, in its dtype.

    A plain loop: numba's ``ndarray.min``/``max`` compile for a second or more.
    """
    lo = height[0, 0]
    hi = height[0, 0]
    for r in range(height.shape[0]):
        for c in range(height.shape[1]):
            v = height[r, c]
            lo = min(lo, v)
            hi = max(hi, v)
    return lo, hi


@njit(cache=True)
def _view_row(height, normal, albedo, view, z_ref, hmin, hmax, r, hit, n_out, a_out):
    """One image row of :func:`view_maps`: hit (N, 2), n_out and a_out (N, 3)."""
    n = height.shape[0]
    dx = view[0] / view[2]
    dy = -view[1] / view[2]
    spread = math.sqrt(dx * dx + dy * dy)
    relief = max(hmax - hmin, 1e-6)
    dz = relief / 16.0
    if spread * dz > 0.25:
        dz = 0.25 / spread
    steps = math.ceil(relief / dz) + 1
    for c in range(n):
        z_prev = hmax
        f_prev = z_prev - sample(height, c + (z_prev - z_ref) * dx, r + (z_prev - z_ref) * dy)
        z_hit = hmax
        if f_prev > 0.0:
            z_hit = hmin
            for k in range(1, steps + 1):
                z = max(hmax - k * dz, hmin)
                f = z - sample(height, c + (z - z_ref) * dx, r + (z - z_ref) * dy)
                if f <= 0.0:
                    z_hit = z_prev - f_prev * (z_prev - z) / (f_prev - f)
                    break
                z_prev = z
                f_prev = f
        x = c + (z_hit - z_ref) * dx
        y = r + (z_hit - z_ref) * dy
        x -= n * math.floor(x / n)
        y -= n * math.floor(y / n)
        hit[c, 0] = x
        hit[c, 1] = y
        r0, r1, c0, c1, ax, ay = _taps(x, y, n)
        norm = 0.0
        for ch in range(3):
            val = _lerp2(normal[:, :, ch], r0, r1, c0, c1, ax, ay)
            n_out[c, ch] = val
            norm += val * val
            a_out[c, ch] = _lerp2(albedo[:, :, ch], r0, r1, c0, c1, ax, ay)
        norm = math.sqrt(norm)
        for ch in range(3):
            n_out[c, ch] /= norm


@njit(cache=True, parallel=True, nogil=True)
def view_maps(height, normal, albedo, views, z_ref, hit, n_out, a_out):
    """What each pixel sees from each view: the visible point of the height field.

    The pixel at (x, y) of the image, rectified to the plane ``z = z_ref``,
    looks along ``-view``; the ray is marched down from the top of the
    relief (steps of at most 1/16 of the relief and 1/4 pixel sideways) and
    the first crossing below the surface is refined linearly (parallax, and
    masking by the relief itself).

    Parameters
    ----------
    height : (N, N) float32 pixels
    normal : (N, N, 3) float32 unit normals in the surface frame
    albedo : (N, N, 3) float32
    views : (m, 3) float64 unit vectors towards the camera, ``z > 0``
    z_ref : float, height of the reference plane (pixels)
    hit : (m, N, N, 2) float32 out, visible point ``(x, y)`` in [0, N)
    n_out : (m, N, N, 3) float32 out, unit normal there
    a_out : (m, N, N, 3) float32 out, albedo there
    """
    n = height.shape[0]
    hmin, hmax = _relief(height)
    for q in prange(views.shape[0] * n):
        i = q // n
        r = q % n
        _view_row(
            height,
            normal,
            albedo,
            views[i],
            z_ref,
            hmin,
            hmax,
            r,
            hit[i, r],
            n_out[i, r],
            a_out[i, r],
        )


@njit(cache=True)
def _shadow_row(height, light, half_width, hmin, hmax, r, out):
    """One row of :func:`shadow_maps`: out (N,)."""
    n = height.shape[0]
    dx = light[0]
    dy = -light[1]
    rho = math.sqrt(dx * dx + dy * dy)
    if rho < 1e-12:  # light at the normal: nothing rises above it
        out[:] = 1.0
        return
    elevation = math.atan2(light[2], rho)
    ux = dx / rho
    uy = dy / rho
    lowest = elevation - half_width
    reach = float(n)
    if lowest > 0.0:
        reach = min(reach, (hmax - hmin) / math.tan(lowest))
    ds = 0.5
    steps = math.ceil(reach / ds)
    for c in range(n):
        h0 = height[r, c]
        best = -1e30
        for k in range(1, steps + 1):
            s = k * ds
            slope = (sample(height, c + s * ux, r + s * uy) - h0) / s
            if slope > best:
                best = slope
        t = (elevation - math.atan(best) + half_width) / (2.0 * half_width)
        t = min(max(t, 0.0), 1.0)
        out[c] = t * t * (3.0 - 2.0 * t)


@njit(cache=True, parallel=True, nogil=True)
def shadow_maps(height, lights, half_width, out):
    """Soft self-shadowing of every texel under each distant light.

    The horizon towards the light is the largest elevation of the relief seen
    from the texel along the light's azimuth (samples every half pixel, as far
    as anything could rise above the penumbra); the texel is lit by
    ``smoothstep`` of (light elevation - horizon) over ``[-half_width, half_width]``.

    Parameters
    ----------
    height : (N, N) float32 pixels
    lights : (m, 3) float64 unit vectors towards the lights
    half_width : float, half the penumbra angle (radians), > 0
    out : (m, N, N) float32 out, 1 lit, 0 in shadow
    """
    n = height.shape[0]
    hmin, hmax = _relief(height)
    for q in prange(lights.shape[0] * n):
        i = q // n
        r = q % n
        _shadow_row(height, lights[i], half_width, hmin, hmax, r, out[i, r])


@njit(cache=True, inline="always")
def _smith_g1(cos_t, a2):
    """Smith masking of the GGX distribution (``a2`` = roughness squared)."""
    return 2.0 * cos_t / (cos_t + math.sqrt(a2 + (1.0 - a2) * cos_t * cos_t))


@njit(cache=True, parallel=True, nogil=True)
def shade(view_slot, light_slot, views, lights, hit, normal, albedo, shadow, alpha, f0, fill, out):
    """Images of a batch of conditions from per-view and per-light maps.

    Per texel, with normal ``n`` and albedo ``rho`` at the visible point and
    the shadow ``S`` there (bilinear in the light's shadow map)::

        L = (rho / pi + D G F / (4 n.l n.v)) * n.l * S + fill * rho / pi * l_z

    ``D`` is the GGX distribution (roughness ``alpha``), ``G`` the separable
    Smith masking-shadowing, ``F`` Schlick's Fresnel (``f0`` at normal
    incidence) at the half vector; ``n.l <= 0`` gives no direct light. The
    fill term is light scattered between fibres: it follows the macroscopic
    irradiance ``l_z`` and ignores the local relief.

    Parameters
    ----------
    view_slot, light_slot : (k,) int64, row of ``hit``/``normal``/``albedo`` and of ``shadow``
    views, lights : (k, 3) float64 unit vectors of each condition
    hit : (m, N, N, 2) float32, visible points per view (:func:`view_maps`)
    normal, albedo : (m, N, N, 3) float32, per view
    shadow : (p, N, N) float32, per light (:func:`shadow_map`)
    alpha, f0, fill : float
    out : (k, N, N, 3) float32 out
    """
    k = view_slot.shape[0]
    n = out.shape[1]
    a2 = alpha * alpha
    for q in prange(k * n):
        i = q // n
        r = q % n
        vs = view_slot[i]
        sh = shadow[light_slot[i]]
        vx, vy, vz = views[i, 0], views[i, 1], views[i, 2]
        lx, ly, lz = lights[i, 0], lights[i, 1], lights[i, 2]
        hx, hy, hz = vx + lx, vy + ly, vz + lz
        inv = 1.0 / math.sqrt(hx * hx + hy * hy + hz * hz)
        hx, hy, hz = hx * inv, hy * inv, hz * inv
        m = 1.0 - max(vx * hx + vy * hy + vz * hz, 0.0)
        fresnel = f0 + (1.0 - f0) * m * m * m * m * m
        ambient = fill * max(lz, 0.0) / math.pi
        for c in range(n):
            nx, ny, nz = normal[vs, r, c, 0], normal[vs, r, c, 1], normal[vs, r, c, 2]
            nl = nx * lx + ny * ly + nz * lz
            diffuse = ambient
            spec = 0.0
            if nl > 0.0:
                r0, r1, c0, c1, ax, ay = _taps(hit[vs, r, c, 0], hit[vs, r, c, 1], n)
                lit = _lerp2(sh, r0, r1, c0, c1, ax, ay)
                if lit > 0.0:
                    nv = max(nx * vx + ny * vy + nz * vz, 1e-4)
                    nh = max(nx * hx + ny * hy + nz * hz, 0.0)
                    d = nh * nh * (a2 - 1.0) + 1.0
                    g = _smith_g1(nl, a2) * _smith_g1(nv, a2)
                    spec = a2 / (math.pi * d * d) * g * fresnel / (4.0 * nv) * lit
                    diffuse += nl * lit / math.pi
            for ch in range(3):
                out[i, r, c, ch] = albedo[vs, r, c, ch] * diffuse + spec
