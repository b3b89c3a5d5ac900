"""The samples of a pixel share its condition taps: the grouping rule, the grouped
shading kernel against the per-sample one, and the bound on what sharing changes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_render_samples import SIZE, minified  # noqa: F401 (fixture)

from hdt_pipeline.grids import grid, to_vector
from hdt_pipeline.lookup import shading
from hdt_pipeline.lookup.conditions import build_interpolation
from hdt_pipeline.render import RenderParams, render_scene


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def test_close_directions_share_far_ones_split_and_singletons_stay_bit_exact(rng):
    base = unit(np.array([0.2, 0.1, 0.9]))
    step = np.radians(0.1)  # well inside SHARE_ANGLE
    near = unit(base + step * rng.standard_normal((4, 3)))
    far = near.copy()
    far[2] = unit(base + np.array([0.1, 0.0, 0.0]))  # about 6 deg off
    lone = unit(rng.standard_normal(3) * [1, 1, 0] + [0, 0, 2])
    view = np.concatenate([near, far, lone[None]])
    light = view[:, None, ::-1].copy()  # one light, also unit
    start = np.array([0, 4, 8, 9])
    bounds, g_view, g_light = shading.shared_directions(view, light, start)
    # group 0 shares (one group), group 1 splits into its 4 samples, group 2 is alone
    np.testing.assert_array_equal(bounds, [0, 4, 5, 6, 7, 8, 9])
    np.testing.assert_allclose(g_view[0], unit(near.sum(axis=0)), atol=1e-15)
    np.testing.assert_allclose(g_light[0, 0], unit(near[:, ::-1].sum(axis=0)), atol=1e-15)
    assert np.array_equal(g_view[1:], view[4:]) and np.array_equal(g_light[1:], light[4:])
    # every sample alone: returned as given
    alone = shading.shared_directions(view, light, np.arange(10))
    assert alone[1] is view and alone[2] is light


@pytest.mark.parametrize("interp", ["cubic", "barycentric"])
def test_grouped_shading_is_the_per_sample_shading_with_the_groups_taps(interp, rng):
    g = grid("coarse")
    method = build_interpolation(interp, g.conditions)
    n_groups, per = 40, 4
    theta = rng.uniform(0, np.radians(70), (n_groups, 2))
    phi = rng.uniform(0, 2 * np.pi, (n_groups, 2))
    view, light = to_vector(theta[:, 0], phi[:, 0]), to_vector(theta[:, 1], phi[:, 1])[:, None]
    taps = method.factored(view, light)
    start = np.arange(0, n_groups * per + 1, per)
    m = n_groups * per
    # samples a fraction of a texel apart, so that their bilinear corners overlap
    st = np.repeat(rng.random((n_groups, 2)), per, axis=0) + rng.uniform(0, 0.02, (m, 2))
    scale = rng.uniform(0.5, 2.0, (m, 1, 3))
    scale[::7] = 0.0  # a sample the light does not reach
    texels = rng.random((16, 16, g.n, 3)).astype(np.float32)
    smap = np.stack(np.meshgrid(np.arange(16), np.arange(16), indexing="ij"), -1).astype(np.int32)
    row_of = np.arange(g.n, dtype=np.int64)
    grouped = taps.shade(st, start, row_of, scale, texels, smap)
    group = np.repeat(np.arange(n_groups), per)
    alone = dataclasses.replace(
        taps,
        **{
            f.name: np.ascontiguousarray(getattr(taps, f.name)[group])
            for f in dataclasses.fields(taps)
            if f.name not in ("views", "table")
        },
    )
    per_sample = alone.shade(st, np.arange(m + 1), row_of, scale, texels, smap)
    np.testing.assert_array_equal(grouped, per_sample)
    assert np.all(grouped[::7] == 0.0) and np.all(grouped[1::7] > 0.0)


def test_sharing_moves_the_render_far_less_than_the_filtering_it_serves(minified, monkeypatch):  # noqa: F811
    scene, store = minified
    shared, _ = render_scene(scene, store, RenderParams(SIZE, SIZE, samples=4))
    monkeypatch.setattr(shading, "SHARE_ANGLE", 0.0)  # every sample its own taps
    exact, _ = render_scene(scene, store, RenderParams(SIZE, SIZE, samples=4))
    one, _ = render_scene(scene, store, RenderParams(SIZE, SIZE, samples=1))
    assert not np.array_equal(shared, exact)  # the pixels did share
    np.testing.assert_array_equal(shared[..., 3], exact[..., 3])
    rms = lambda x: float(np.sqrt(np.mean(x[..., :3] ** 2)))  # noqa: E731
    assert rms(shared - exact) < 1e-3 * rms(exact)
    assert rms(shared - exact) < 1e-2 * rms(exact - one)
