"""Stores straight from texels (``hdt_pipeline.capture.stores``): the one builder of tests
and benchmarks, its attributes, and that a bad call leaves nothing on disk."""

from __future__ import annotations

import numpy as np
import pytest

from hdt_pipeline.capture import capture_store, render_conditions, store_from_texels
from hdt_pipeline.colour_names import DEFAULT_CONFIG, LINEAR_REC709
from hdt_pipeline.errors import ParameterError, StoreError
from hdt_pipeline.grids import grid
from hdt_pipeline.schemas import validate
from hdt_pipeline.store import check_store, open_store, read_conditions


def test_capture_store_holds_the_oracle_on_the_grid(tmp_path):
    path = capture_store(tmp_path / "w.hdt", "weave", "coarse-light", 16, seed=2, dtype="float32")
    st = open_store(path)
    g = grid("coarse-light")
    np.testing.assert_array_equal(st.conditions, g.conditions)
    expect = render_conditions("weave", g.conditions, 16, seed=2)
    np.testing.assert_array_equal(read_conditions(st, list(range(g.n))), expect)
    assert check_store(path) == []
    validate(st.attrs, "store", path)
    assert st.attrs["grid"] == "coarse-light"
    assert st.attrs["colorspace"] == {
        "config": DEFAULT_CONFIG,
        "input": [LINEAR_REC709],
        "working": LINEAR_REC709,
    }
    assert st.attrs["source"] == {
        "kind": "procedural",
        "material": "weave",
        "seed": 2,
        "images": g.n,
        "size": [16, 16],
        "channels": 3,
    }
    assert st.attrs["provenance"]["stage"] == "capture"
    assert st.attrs["provenance"]["params"]["grid"] == "coarse-light"


def test_texels_on_a_grid_name_or_on_conditions(tmp_path, rng):
    texels = rng.random((19, 6, 5, 2), dtype=np.float32)
    named = open_store(store_from_texels(tmp_path / "a.hdt", "coarse-light", texels))
    assert named.attrs["grid"] == "coarse-light" and named.dtype == "float16"
    got = read_conditions(named, list(range(19)))
    np.testing.assert_array_equal(got, texels.astype(np.float16).astype(np.float32))
    cond = grid("coarse").conditions[:19]
    raw = store_from_texels(
        tmp_path / "b.hdt",
        cond,
        texels,
        colorspace="ACEScg",
        source={"kind": "test", "name": "noise"},
        dtype="float32",
    )
    st = open_store(raw)
    assert "grid" not in st.attrs
    np.testing.assert_array_equal(st.conditions, cond)
    np.testing.assert_array_equal(read_conditions(st, list(range(19))), texels)
    assert st.attrs["colorspace"]["working"] == "ACEScg" == st.attrs["colorspace"]["input"][0]
    assert st.attrs["source"] == {
        "kind": "test",
        "name": "noise",
        "images": 19,
        "size": [6, 5],
        "channels": 2,
    }
    assert set(named.attrs) - {"grid"} == set(st.attrs)  # the same attributes either way
    assert check_store(raw) == []


def test_texels_that_do_not_fit_the_conditions_write_nothing(tmp_path, rng):
    with pytest.raises(StoreError, match=r"\(19, H, W, C\)"):
        store_from_texels(tmp_path / "s.hdt", "coarse-light", rng.random((18, 4, 4, 3)))
    with pytest.raises(StoreError, match=r"\(19, H, W, C\)"):
        store_from_texels(tmp_path / "s.hdt", "coarse-light", rng.random((19, 4, 4)))
    with pytest.raises(ParameterError, match="unknown grid"):
        capture_store(tmp_path / "s.hdt", "towel", "nowhere", 16)
    assert list(tmp_path.iterdir()) == []
