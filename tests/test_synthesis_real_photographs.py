"""Real photographs as single-condition captures: ratios that must never round past their bounds.

A grey photograph read as RGB has three identical channels, so its feature
covariance has rank one: the fraction of variance a projection keeps is exactly
1, and an estimate that rounds past it used to fail the synthesis group's schema
(``coherence_variance_kept`` 1.00004 on the brick crop below).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import TEST_DATA
from test_ingest_support import write_capture

from hdt_pipeline.colour_names import SRGB_REC709
from hdt_pipeline.images import read_image
from hdt_pipeline.synthesis.features import normalise, pca_basis
from hdt_pipeline.synthesis.metrics import patch_coherence

PHOTOS = TEST_DATA / "textures" / "skimage"


def photo_rgb(name: str, size: int = 128, offset: int = 0) -> np.ndarray:
    """A (size, size, 3) float32 crop of a grey photograph, the grey in every channel."""
    grey = read_image(PHOTOS / f"{name}.png")[offset : offset + size, offset : offset + size, :1]
    return np.repeat(grey, 3, axis=2).astype(np.float32)


@pytest.mark.parametrize("name", ["brick", "grass", "gravel"])
@pytest.mark.parametrize("offset", [0, 128, 256])
def test_coherence_variance_kept_stays_within_one(name, offset):
    features = normalise(photo_rgb(name, offset=offset), 16)
    _, kept = patch_coherence(features, features)
    assert 0.0 <= kept <= 1.0


def test_pca_kept_fraction_is_exactly_one_with_every_axis(rng):
    x = rng.standard_normal((500, 3)) @ rng.standard_normal((3, 6))  # rank 3 in 6 dimensions
    assert pca_basis(x, 6)[2] == 1.0
    assert 0.0 <= pca_basis(x, 2)[2] < 1.0
    assert pca_basis(np.ones((10, 4)), 2)[2] == 1.0


def test_single_condition_photograph_runs_end_to_end(tmp_path, hdt):
    pixels = photo_rgb("brick")
    manifest = write_capture(
        tmp_path / "cap", [pixels], colorspace=SRGB_REC709, ext="png", dtype="uint8"
    )
    store = tmp_path / "s.hdt"
    for args in (
        ("ingest", manifest, "--out", store),
        ("analyze", store, "--keep", "1"),
        ("synthesize", store, "--size", "256", "--method", "quilt", "--name", "q"),
    ):
        done = hdt(*args, "--json")
        assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert 0.0 <= summary["metrics"]["coherence_variance_kept"] <= 1.0
    attrs = json.loads((store / "analysis" / "zarr.json").read_text())["attributes"]
    assert 0.0 <= attrs["explained_ratio"] <= 1.0
