"""``cubic``: the ring-tap kernel against a plain reference, exactness, clamping,
refusal of scattered sets, reading only the conditions its taps touch, and the
cosine factored out of every mode."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from test_render_support import analytic_btf, make_store, quad, write_asset

from hdt_pipeline.asset import read_asset
from hdt_pipeline.errors import ParameterError
from hdt_pipeline.grids import directions, grid, to_vector
from hdt_pipeline.lookup.conditions import build_interpolation
from hdt_pipeline.lookup.gains import tap_gains
from hdt_pipeline.lookup.rings import TURN_FRACTION, RingSet
from hdt_pipeline.lookup.shading import shading_inputs
from hdt_pipeline.raster import rasterize
from hdt_pipeline.render import RenderParams, render_scene
from hdt_pipeline.store import open_store


# --------------------------------------------------------------------------- reference
def hermite(knots, values, x, has_first=True, has_last=True):
    """Plain non-uniform Catmull-Rom through (knots[i], values[i]) at x in [knots[1], knots[2]]."""
    k0, k1, k2, k3 = knots
    p0, p1, p2, p3 = values
    m1 = (p2 - p0) / (k2 - k0) if has_first else (p2 - p1) / (k2 - k1)
    m2 = (p3 - p1) / (k3 - k1) if has_last else (p2 - p1) / (k2 - k1)
    h = k2 - k1
    s = (x - k1) / h
    return (
        (2 * s**3 - 3 * s**2 + 1) * p1
        + (s**3 - 2 * s**2 + s) * h * m1
        + (-2 * s**3 + 3 * s**2) * p2
        + (s**3 - s**2) * h * m2
    )


def ring_value(theta_deg, ring, value, phi):
    """A ring's periodic Catmull-Rom in phi of ``value(direction, turn)``, ``turn`` the
    query's phi minus the knot's (0 for a ring of one direction)."""
    members, phis = ring
    if len(members) == 1:
        return value(members[0], 0.0)
    n = len(members)
    k = max([j for j in range(n) if phis[j] <= phi], default=-1)
    knots, vals = [], []
    for r in range(k - 1, k + 3):
        knots.append(phis[r % n] + 2 * np.pi * (r // n))
        vals.append(value(members[r % n], phi - knots[-1]))
    return hermite(knots, vals, phi)


def reference_value(dirs, values, theta, phi):
    """Plain separable Catmull-Rom at (theta, phi) of per-direction ``values`` (n,), or
    of ``values(direction, turn)`` (a callable, see :func:`ring_value`)."""
    if not callable(values):
        table = values

        def values(i, turn):
            return table[i]

    key = np.round(np.degrees(dirs[:, 0]), 4)
    rings = []
    for t in np.unique(key):
        members = [int(i) for i in np.flatnonzero(key == t)]
        members.sort(key=lambda i: dirs[i, 1])
        rings.append((float(dirs[members, 0].mean()) if t else 0.0, members))
    knots = [r[0] for r in rings]
    ring_at = [(r[1], [dirs[i, 1] for i in r[1]]) for r in rings]
    shift = [0.0] * len(rings)
    if knots[0] == 0.0:  # the mirrored ring across the pole
        knots.insert(0, -knots[1])
        ring_at.insert(0, ring_at[1])
        shift.insert(0, np.pi)

    def at(r):
        return ring_value(knots[r], ring_at[r], values, (phi + shift[r]) % (2 * np.pi))

    first = 1 if shift[0] else 0
    if theta >= knots[-1]:
        return at(len(knots) - 1)
    if theta <= knots[first]:
        return at(first)
    i = max(j for j in range(first, len(knots)) if knots[j] <= theta)
    has_first, has_last = i >= 1, i + 2 < len(knots)
    kk = [
        knots[i - 1] if has_first else 0.0,
        knots[i],
        knots[i + 1],
        knots[i + 2] if has_last else 0.0,
    ]
    vv = [at(i - 1) if has_first else 0.0, at(i), at(i + 1), at(i + 2) if has_last else 0.0]
    return hermite(kk, vv, theta, has_first, has_last)


@pytest.mark.parametrize("name", ["coarse", "medium", "ubo81", "ubo151"])
def test_ring_taps_match_the_plain_reference(name, rng):
    dirs = np.array(directions(name))
    rings = RingSet.build(dirs, "light")
    q = np.stack([rng.uniform(0, np.radians(85), 60), rng.uniform(0, 2 * np.pi, 60)], 1)
    idx, w = rings.locate(to_vector(q[:, 0], q[:, 1]))
    values = rng.random(dirs.shape[0])
    got = np.sum(values[idx] * w, axis=1)
    expect = [reference_value(dirs, values, t, p) for t, p in q]
    np.testing.assert_allclose(got, expect, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)


def relative_reference(view_dirs, light_dirs, table, values, q):
    """Plain ``cubic`` (relative azimuth) of per-condition ``values`` at q (4,) radians:
    the light's Catmull-Rom of, for each light tap, the view's at phi_v - f turn."""

    def at_light(j, turn):
        return reference_value(view_dirs, values[table[:, j]], q[0], q[1] - TURN_FRACTION * turn)

    return reference_value(light_dirs, at_light, q[2], q[3])


@pytest.mark.parametrize("name", ["medium", "ubo81"])
def test_relative_cubic_matches_the_plain_reference(name, rng):
    g = grid(name)
    method = build_interpolation("cubic", g.conditions)
    q = np.stack([rng.uniform(0, np.radians(80), (2, 12)), rng.uniform(0, 2 * np.pi, (2, 12))], -1)
    q = np.concatenate([q[0], q[1]], axis=1)
    q[0, 2] = 0.0  # the light at the pole
    q[1, 2] = np.radians(7.0)  # between the pole and the first ring (the mirror)
    values = rng.random(g.n)
    idx, w = method.taps(to_vector(q[:, 0], q[:, 1]), to_vector(q[:, 2], q[:, 3])[:, None])
    got = np.sum(values[idx[:, 0]] * w[:, 0], axis=1)
    views, lights = np.array(g.views), np.array(g.lights)
    expect = [relative_reference(views, lights, method.condition_of, values, c) for c in q]
    np.testing.assert_allclose(got, expect, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(w.sum(axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("name", ["medium", "coarse"])
def test_used_rows_leave_out_only_rows_held_already(name, rng):
    """With rows held, the taps of a light tap and view ring whose rows are all held are
    not located: the rows marked then, with those held, are every row the taps read."""
    g = grid(name)
    method = build_interpolation("cubic", g.conditions)
    m = 3000
    view = to_vector(rng.uniform(0, np.radians(75), m), rng.uniform(0, 2 * np.pi, m))
    light = to_vector(rng.uniform(0, np.radians(75), m), rng.uniform(0, 2 * np.pi, m))[:, None]
    taps = method.factored(view, light)
    scale = np.ones((m, 1, 3))
    nothing = np.zeros(g.n, bool)
    every = taps.used_rows(scale, nothing)
    idx, w = taps.expand()
    assert np.array_equal(every, np.isin(np.arange(g.n), idx[w != 0.0]))
    for held in (every & (rng.random(g.n) < 0.8), every, ~nothing):
        marked = taps.used_rows(scale, held)
        assert not np.any(marked & ~every)  # nothing that is not read
        assert np.array_equal(marked | held, every | held)  # nor any read row missed
    assert not taps.used_rows(scale, ~nothing).any()  # all held: nothing located


def test_cubic_is_exact_on_samples_and_reproduces_a_linear_function_of_theta():
    g = grid("medium")
    c = g.conditions
    method = build_interpolation("cubic", c)
    idx, w = method.taps(to_vector(c[:, 0], c[:, 1]), to_vector(c[:, 2], c[:, 3])[:, None])
    assert np.all(np.abs(w[:, 0]).max(axis=1) == 1.0)
    assert np.array_equal(idx[np.arange(g.n), 0, np.argmax(w[:, 0], axis=1)], np.arange(g.n))
    # a function constant along rings and linear in theta between 20 and 60 deg is exact
    dirs = np.array(directions("medium"))
    rings = RingSet.build(dirs, "light")
    theta = np.radians(np.linspace(21, 39, 7))
    i, w = rings.locate(to_vector(theta, np.full(7, 0.3)))
    np.testing.assert_allclose(np.sum(dirs[i, 0] * w, axis=1), theta, rtol=1e-12)


def test_cubic_refuses_a_scattered_set(rng):
    views = np.stack([rng.uniform(0.1, 1.2, 30), rng.uniform(0, 2 * np.pi, 30)], 1)
    with pytest.raises(ParameterError, match="scattered, use barycentric"):
        RingSet.build(views, "view")
    build_interpolation("cubic", grid("ubo151-light").conditions)  # rings of 6..24: fine


# --------------------------------------------------------------------------- shading
@pytest.fixture(scope="module")
def medium_quad(tmp_path_factory):
    d = tmp_path_factory.mktemp("cubic")
    store = make_store(d / "m.hdt", "medium", 16)
    pts, faces, st = quad()
    light = to_vector(np.radians(47.0), np.radians(101.0))
    asset = write_asset(
        d / "q.usda",
        store,
        pts,
        faces,
        st,
        eye=(0.2, 0.3, 3.0),
        target=(0, 0, 0),
        vfov_deg=25.0,
        lights=(("distant", tuple(light), 1.5),),
    )
    return read_asset(asset), open_store(store)


def test_cubic_reads_only_the_conditions_its_taps_touch(medium_quad, monkeypatch):
    shading = importlib.import_module("hdt_pipeline.lookup.shading")
    scene, store = medium_quad
    asked = []
    real = shading.read_conditions
    monkeypatch.setattr(
        shading, "read_conditions", lambda s, i, *d: asked.append(i) or real(s, i, *d)
    )
    image, stats = render_scene(scene, store, RenderParams(20, 20, interp="cubic"))
    # the taps the frame's pixels need, recomputed: exactly the rows read
    frame = rasterize(scene.points, scene.camera, 20, 20, scene.cull)
    covered = np.flatnonzero(frame.covered)
    sh = shading_inputs(
        scene, frame.face.ravel()[covered], frame.bary.reshape(-1, 3)[covered], "vertex", 3
    )
    idx, w = build_interpolation("cubic", store.conditions).taps(sh.view, sh.light)
    assert np.array_equal(np.sort(asked[0]), np.unique(idx[w != 0]))
    assert stats["conditions_read"] == asked[0].size < store.n
    assert image[..., :3].min() >= 0.0


def test_every_mode_divides_the_cosine_out(tmp_path):
    """A BTF that is exactly cos(theta_light) times a constant is reproduced exactly
    off the grid by every mode (the cosine is not blended, it is applied exactly)."""
    from hdt_pipeline.capture import store_from_texels
    from hdt_pipeline.lookup.shading import evaluate
    from hdt_pipeline.tiles import identity_map

    g = grid("coarse")
    texels = np.cos(g.conditions[:, 2])[:, None, None, None] * np.full((1, 4, 4, 3), 0.3)
    store = open_store(store_from_texels(tmp_path / "c.hdt", g.conditions, texels, dtype="float32"))
    q = np.radians([[10.0, 40.0, 44.0, 200.0], [55.0, 300.0, 58.0, 17.0], [20, 0, 80, 45]])
    st = np.full((3, 2), 0.5)
    for mode in ("nearest", "idw", "barycentric", "cubic"):
        method = build_interpolation(mode, g.conditions)
        view = to_vector(q[:, 0], q[:, 1])
        light = to_vector(q[:, 2], q[:, 3])[:, None]
        values, _ = evaluate(store, identity_map(4, 4), method, st, view, light, np.ones((3, 1, 3)))
        np.testing.assert_allclose(values, 0.3 * np.cos(q[:, 2:3]) * np.ones(3), rtol=2e-6)
    assert tap_gains(np.radians([[0, 0, 89.0, 0]]))[0] == pytest.approx(1 / np.cos(np.radians(85)))


def test_cubic_beats_barycentric_on_a_smooth_btf(rng):
    q = np.stack(
        [rng.uniform(0, np.radians(60), (4, 300)), rng.uniform(0, 2 * np.pi, (4, 300))], -1
    )
    q = np.concatenate([q[0], q[1]], axis=1)
    truth = analytic_btf(q, 1)[:, 0, 0, 0] / np.cos(q[:, 2])
    g = grid("medium")
    values = analytic_btf(g.conditions, 1)[:, 0, 0, 0] / np.cos(g.conditions[:, 2])
    errors = {}
    for mode in ("barycentric", "cubic"):
        idx, w = build_interpolation(mode, g.conditions).taps(
            to_vector(q[:, 0], q[:, 1]), to_vector(q[:, 2], q[:, 3])[:, None]
        )
        errors[mode] = np.sqrt(np.mean((np.sum(values[idx[:, 0]] * w[:, 0], 1) - truth) ** 2))
    assert errors["cubic"] < 0.5 * errors["barycentric"], errors


def test_relative_azimuth_halves_the_error_at_an_isotropic_peak(rng):
    """On an isotropic lobe (GGX-like in the half-vector, alpha 0.3, over a floor),
    queried within a few degrees of the mirror direction, ``cubic`` (the view turned
    with each light tap) has about half ``cubic-absolute``'s error on the medium grid
    (measured 0.040 against 0.077 relative RMSE)."""

    def lobe(c):
        h = to_vector(c[:, 0], c[:, 1]) + to_vector(c[:, 2], c[:, 3])
        cos2 = h[:, 2] ** 2 / np.sum(h * h, axis=1)
        return 0.2 + np.exp(-(1.0 - cos2) / cos2 / 0.3**2)

    n = 200
    tl = rng.uniform(np.radians(20), np.radians(60), n)
    pl = rng.uniform(0, 2 * np.pi, n)
    tv = tl + np.radians(rng.uniform(-5, 5, n))
    pv = (pl + np.pi + np.radians(rng.uniform(-8, 8, n))) % (2 * np.pi)
    q = np.stack([tv, pv, tl, pl], 1)
    g = grid("medium")
    values = lobe(g.conditions)
    errors = {}
    for mode in ("cubic-absolute", "cubic"):
        idx, w = build_interpolation(mode, g.conditions).taps(
            to_vector(q[:, 0], q[:, 1]), to_vector(q[:, 2], q[:, 3])[:, None]
        )
        est = np.sum(values[idx[:, 0]] * w[:, 0], axis=1)
        errors[mode] = np.sqrt(np.mean((est - lobe(q)) ** 2) / np.mean(lobe(q) ** 2))
    assert errors["cubic"] < 0.65 * errors["cubic-absolute"], errors
