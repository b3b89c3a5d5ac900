"""The render benchmark's bias statistics: the bootstrap standard error of a ratio of
sums, and the bias from the conditions' mean images agreeing with the full lookup's."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import render as bench
from hdt_pipeline.capture import capture_store, render_conditions, store_from_texels
from hdt_pipeline.grids import grid
from hdt_pipeline.lookup.conditions import build_interpolation
from hdt_pipeline.store import open_store


def test_ratio_of_sums_and_its_standard_error():
    rng = np.random.default_rng(0)
    x = rng.normal(1.0, 0.5, 4000)
    draws = rng.integers(0, x.size, (400, x.size))
    ratio, se = bench._ratio_of_sums(x, np.ones_like(x), draws)
    assert ratio == pytest.approx(x.mean(), rel=1e-12)
    # the bootstrap standard error of a mean is the sample's std / sqrt(n)
    assert se == pytest.approx(x.std() / np.sqrt(x.size), rel=0.15)
    assert bench._ratio_of_sums(0.1 * x, x, draws) == pytest.approx((0.1, 0.0), abs=1e-12)


@pytest.mark.parametrize("mode", ["barycentric", "cubic"])
def test_mean_image_lookup_is_the_mean_of_the_lookup(tmp_path, mode):
    store = open_store(capture_store(tmp_path / "s.hdt", bench.MATERIAL, "coarse", 8))
    queries = bench._off_grid_queries(24, False, np.random.default_rng(1))
    method = build_interpolation(mode, store.conditions)
    full = bench._image_sums(bench._lookup(store, method, queries, 8)) / 64
    means = bench._mean_lookup(method, bench._condition_means(store), queries)
    np.testing.assert_allclose(means, full, rtol=2e-5)
    oracle = bench._oracle_means(queries, 8)
    assert not np.allclose(means, oracle, rtol=1e-3)  # off the grid: an interpolation error


def test_a_lambertian_store_has_no_bias_and_the_glossy_lobe_has_on_the_coarse_grid(tmp_path):
    """Images ``albedo * cos(theta_light)``: the cosine factored out, every mode blends
    a constant, so the mean-image bias is float16's; the glossy lacquer's is not."""
    conditions = grid("coarse").conditions
    queries = bench._off_grid_queries(4000, False, np.random.default_rng(3))
    draws = np.random.default_rng(4).integers(0, 4000, (100, 4000))
    albedo = np.random.default_rng(5).uniform(0.1, 0.6, (8, 8, 3))
    lambert = albedo * np.cos(conditions[:, 2])[:, None, None, None]
    glossy = render_conditions(bench.MATERIAL, conditions, 8)
    exact = albedo.mean(axis=(0, 1)).sum() * np.cos(queries[:, 2])
    for name, texels, truth, modes in (
        ("lambert", lambert, exact, ("nearest", "idw", "barycentric", "cubic")),
        ("glossy", glossy, bench._oracle_means(queries, 8), ("cubic",)),
    ):
        store = open_store(store_from_texels(tmp_path / f"{name}.hdt", conditions, texels))
        means = bench._condition_means(store)
        for mode in modes:
            est = bench._mean_lookup(build_interpolation(mode, conditions), means, queries)
            bias, se = bench._ratio_of_sums(est - truth, truth, draws)
            if name == "lambert":
                assert abs(bias) < 2e-4, mode  # float16 texels
            else:  # the coarse grid under-samples the lobe (BENCHMARKS.md, render)
                assert bias - 2 * se > 3e-3


def test_solid_angle_queries_are_uniform_over_the_cap():
    q = bench._off_grid_queries(20000, False, np.random.default_rng(2), solid_angle=True)
    cos = np.cos(q[:, [0, 2]])
    assert cos.min() >= 0.5 and cos.max() <= 1.0
    # uniform in cos theta over [cos 60 deg, 1]: mean 0.75, while theta uniform gives 0.827
    assert cos.mean() == pytest.approx(0.75, abs=0.005)
