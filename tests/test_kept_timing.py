"""Time against kept conditions (the paper's Fig. 7): the timed step is the analysis's
own feature step, at prefixes of the kept set in ranking order; the store is not touched."""

from __future__ import annotations

import numpy as np
import pytest
from test_render_support import make_store

from hdt_pipeline.analysis import AnalysisParams, analyze
from hdt_pipeline.analysis.analyze import feature_step
from hdt_pipeline.analysis.kept_timing import ranked_kept, time_against_kept
from hdt_pipeline.errors import StoreError
from hdt_pipeline.hashing import hash_file
from hdt_pipeline.pipeline import report_plots
from hdt_pipeline.store import groups, open_store, read_group


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = make_store(tmp_path_factory.mktemp("kt") / "s.hdt", "coarse", 8)
    analyze(
        path, AnalysisParams(keep=48, method="adaptive", refine=0, features=4, seed=3, pairs=500)
    )
    return path


def test_ranked_kept_orders_the_kept_set_by_ranking_position():
    ranking = np.array([4, 0, 3, 1, 2])
    assert ranked_kept(ranking, np.array([0, 1, 4])).tolist() == [4, 0, 1]
    assert ranked_kept(ranking, np.array([2, 3])).tolist() == [3, 2]


def test_the_timed_step_is_the_analysis_feature_step(store):
    arrays, attrs = read_group(store, groups.ANALYSIS, only=("kept", groups.FEATURES))
    given = attrs["provenance"]["params"]
    params = AnalysisParams(features=given["features"], seed=given["seed"], pairs=given["pairs"])
    _, proj, agreement = feature_step(open_store(store), arrays["kept"], params)
    h, w = arrays[groups.FEATURES].shape[:2]
    np.testing.assert_array_equal(proj.features.reshape(h, w, -1), arrays[groups.FEATURES])
    assert agreement == attrs["feature_agreement"]


def test_time_against_kept_times_prefixes_and_leaves_the_store_alone(store):
    before = {p: hash_file(p) for p in sorted(store.rglob("*")) if p.is_file()}
    timing = time_against_kept(store, fractions=(1 / 16, 1 / 8, 1 / 4, 1 / 2, 1 / 100))
    after = {p: hash_file(p) for p in sorted(store.rglob("*")) if p.is_file()}
    assert before == after
    assert timing["conditions"] == 361 and timing["kept"] == 48
    assert timing["counts"] == [3, 6, 12, 24]  # 48 / 100 rounds to no condition: skipped
    assert len(timing["seconds"]) == 4 and all(s > 0 for s in timing["seconds"])
    png = report_plots.time_against_kept(timing, "s (greedy)", 0.5)
    assert png.startswith(b"\x89PNG")
    assert (
        report_plots.time_against_kept({**timing, "counts": [], "seconds": []}, "x", None) is None
    )


def test_time_against_kept_needs_an_analysis(tmp_path):
    bare = make_store(tmp_path / "bare.hdt", "coarse", 4)
    with pytest.raises(StoreError, match="analysis"):
        time_against_kept(bare)
