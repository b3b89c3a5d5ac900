"""The rank correlation of the feature check agrees with scipy's Spearman."""

import numpy as np
import pytest
from scipy import stats

from hdt_pipeline.analysis import features


@pytest.mark.parametrize("ties", [False, True])
def test_average_ranks_and_spearman_match_scipy(ties):
    rng = np.random.default_rng(3)
    x = rng.random(500)
    y = x + 0.3 * rng.random(500)
    if ties:
        x, y = np.round(x * 20), np.round(y * 7)
    np.testing.assert_array_equal(features.average_ranks(x), stats.rankdata(x))
    want = stats.spearmanr(x, y).statistic
    assert features._rank_correlation(x, y) == pytest.approx(want, abs=1e-12)
