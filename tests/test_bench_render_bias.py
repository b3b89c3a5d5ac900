"""The render benchmark's bias statistics: the bootstrap standard error of a ratio of
sums, and the bias from the conditions' mean images agreeing with the full lookup's."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import render as bench
from hdt_pipeline.capture import capture_store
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


def test_solid_angle_queries_are_uniform_over_the_cap():
    q = bench._off_grid_queries(20000, False, np.random.default_rng(2), solid_angle=True)
    cos = np.cos(q[:, [0, 2]])
    assert cos.min() >= 0.5 and cos.max() <= 1.0
    # uniform in cos theta over [cos 60 deg, 1]: mean 0.75, while theta uniform gives 0.827
    assert cos.mean() == pytest.approx(0.75, abs=0.005)
