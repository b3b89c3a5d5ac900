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
from hdt_pipeline.render.render import pixel_blocks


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


def test_a_block_shares_as_one_or_each_of_its_pixels_is_tried_alone(rng):
    base = unit(np.array([0.2, 0.1, 0.9]))
    near = unit(base + np.radians(0.1) * rng.standard_normal((12, 3)))
    view = near.copy()
    view[8] = unit(base + np.array([0.1, 0.0, 0.0]))  # about 6 deg off: pixel 2 splits
    light = view[:, None, ::-1].copy()
    start = np.arange(0, 13, 4)  # three pixels of 4 samples
    # one block of all three: it cannot share, pixels 0 and 1 still do, pixel 2 splits
    bounds, g_view, _ = shading.shared_directions(view, light, start, np.array([0, 3]))
    np.testing.assert_array_equal(bounds, [0, 4, 8, 9, 10, 11, 12])
    np.testing.assert_allclose(g_view[1], unit(near[4:8].sum(axis=0)), atol=1e-15)
    # a block of the first two pixels shares as one group, at the mean of their 8 samples
    bounds, g_view, g_light = shading.shared_directions(view, light, start, np.array([0, 2, 3]))
    np.testing.assert_array_equal(bounds, [0, 8, 9, 10, 11, 12])
    np.testing.assert_allclose(g_view[0], unit(near[:8].sum(axis=0)), atol=1e-15)
    np.testing.assert_allclose(g_light[0, 0], unit(near[:8, ::-1].sum(axis=0)), atol=1e-15)
    # blocks of one pixel each: the pixels' own rule
    alone = shading.shared_directions(view, light, start, np.arange(4))
    for got, want in zip(alone, shading.shared_directions(view, light, start), strict=True):
        np.testing.assert_array_equal(got, want)


def test_pixel_blocks_visit_each_pixel_once_block_by_block():
    order, block = pixel_blocks(3, 5, 2)  # a cut last row and column
    assert sorted(order.tolist()) == list(range(15))
    np.testing.assert_array_equal(order[:4], [0, 1, 5, 6])  # the first 2 x 2 block
    np.testing.assert_array_equal(order[8:10], [4, 9])  # the cut column's block
    assert np.all(np.diff(block[order]) >= 0)
    np.testing.assert_array_equal(block.reshape(3, 5)[2], [3, 3, 4, 4, 5])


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


def test_blocks_of_pixels_share_where_their_directions_agree(minified, monkeypatch):  # noqa: F811
    """At 4x the size the pixels are about 0.4 deg apart: 2 x 2 blocks share one set of
    taps, the image stays within the pixels' own bound of the exact one, and one sample
    a pixel is still every sample alone."""
    scene, store = minified
    size = 4 * SIZE
    groups = []
    real = shading.shared_directions

    def counted(view, light, start, blocks=None):
        out = real(view, light, start, blocks)
        groups.append((start.size - 1, out[0].size - 1))
        return out

    monkeypatch.setattr(shading, "shared_directions", counted)
    shared, stats = render_scene(scene, store, RenderParams(size, size, samples=4))
    pixels = sum(g for g, _ in groups)
    sets = sum(s for _, s in groups)
    assert pixels == stats["pixels_covered"] and sets < 0.5 * pixels  # blocks shared
    groups.clear()
    one, _ = render_scene(scene, store, RenderParams(size, size, samples=1))
    assert sum(s for _, s in groups) == np.count_nonzero(one[..., 3])  # each sample alone
    monkeypatch.setattr(shading, "SHARE_ANGLE", 0.0)
    exact, _ = render_scene(scene, store, RenderParams(size, size, samples=4))
    assert render_scene(scene, store, RenderParams(size, size, samples=1))[0].tobytes() == (
        one.tobytes()
    )
    rms = lambda x: float(np.sqrt(np.mean(x[..., :3] ** 2)))  # noqa: E731
    np.testing.assert_array_equal(shared[..., 3], exact[..., 3])
    assert 0 < rms(shared - exact) < 1e-3 * rms(exact)
