"""Sampled and streamed quality metrics: the same numbers where they must be, bounded work."""

from __future__ import annotations

import numpy as np
import pytest
from test_synthesis import SMALL, blob_texels, make_store

from hdt_pipeline.store import open_store, read_group
from hdt_pipeline.synthesis import SynthesisParams, synthesize
from hdt_pipeline.synthesis import metrics as M
from hdt_pipeline.synthesis.synthesize import synthesize_map
from hdt_pipeline.tiles import gather


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return make_store(tmp_path_factory.mktemp("metrics") / "blobs.hdt", blob_texels())


@pytest.fixture(scope="module")
def vals():
    return M.texel_vectors(blob_texels())


def quilted(vals, size, wrap):
    params = SynthesisParams(width=size, height=size, method="quilt", tileable=wrap, **SMALL)
    return synthesize_map(vals, params)


@pytest.mark.parametrize("wrap", [False, True])
def test_seam_error_summed_by_rows_is_the_mean_over_edges(vals, wrap):
    smap = quilted(vals, 70, wrap)
    cost, valid = M.seam_map(vals, smap, wrap)
    assert M.seam_error(vals, smap, wrap) == pytest.approx(float(cost[valid].mean()), rel=1e-12)


@pytest.mark.parametrize("wrap", [False, True])
def test_structure_over_channel_groups_is_the_whole_computation(vals, wrap, monkeypatch):
    smap = quilted(vals, 60, wrap)
    tile = gather(vals, smap)
    whole = M.structure_distance(vals, tile, wrap)  # the tile given: one group of all channels
    monkeypatch.setattr(M, "CHUNK_BYTES", 1)  # one channel at a time
    assert M.structure_distance(vals, None, wrap, smap) == pytest.approx(whole, rel=1e-12)


def test_structure_against_a_reference_compares_with_its_autocorrelation(vals, monkeypatch):
    smap = quilted(vals, 60, False)
    tile = gather(vals, smap)
    # the exemplar as its own reference: the metric itself
    plain = M.structure_distance(vals, tile, False)
    assert M.structure_distance(vals, tile, False, reference=vals) == plain
    # a larger reference: the same lags and weights, its autocorrelation in the exemplar's place
    rng = np.random.default_rng(3)
    ref = rng.random((80, 72, vals.shape[2])).astype(np.float32)
    lag = min(vals.shape[0], vals.shape[1]) // 2
    lags = np.abs(np.arange(-lag, lag + 1))
    pairs = (vals.shape[0] - lags)[:, None] * (vals.shape[1] - lags)[None, :].astype(np.float64)
    diff = np.abs(M.autocorrelation(tile, lag, False) - M.autocorrelation(ref, lag, False))
    per_channel = np.sum(diff * pairs, axis=(1, 2)) / pairs.sum()
    var = np.var(vals.reshape(-1, vals.shape[2]).astype(np.float64), axis=0)
    want = float(np.sum(var / var.sum() * per_channel))
    got = M.structure_distance(vals, tile, False, reference=ref)
    assert got == pytest.approx(want, rel=1e-9)
    assert abs(got - plain) > 0.01  # white noise has none of the exemplar's structure
    monkeypatch.setattr(M, "CHUNK_BYTES", 1)  # one channel at a time, the map gathered
    assert M.structure_distance(vals, None, False, smap, reference=ref) == pytest.approx(got)


def test_patch_coherence_gathers_only_what_it_samples(vals):
    smap = quilted(vals, 64, True)
    got = M.patch_coherence(vals, None, smap)
    want = M.patch_coherence(vals, gather(vals, smap), smap)
    assert got == want


def test_sampled_structure_reads_the_whole_tile_when_it_fits_a_window(vals):
    smap = quilted(vals, 40, True)
    lag = min(32, 40) // 2
    assert M.windows(smap.shape[:2], M.WINDOW_LAGS * lag, M.SAMPLE_WINDOWS, True) is None
    big = quilted(vals, 200, True)
    corners = M.windows(big.shape[:2], M.WINDOW_LAGS * lag, M.SAMPLE_WINDOWS, True)
    assert corners.shape == (M.SAMPLE_WINDOWS, 2)


def test_sampled_structure_estimates_the_full_one(vals):
    # windows of the tile see the same autocorrelation as the whole tile, near enough;
    # plain placement: on this 32 x 32 exemplar the reuse cost halves the blob lattice's
    # structure, which leaves too little margin against noise for the second check
    plain = {"reuse": 0.0, "jitter": False, **SMALL}
    smap = synthesize_map(vals, SynthesisParams(width=240, height=240, method="quilt", **plain))
    lag = 16
    corners = M.windows(smap.shape[:2], M.WINDOW_LAGS * lag, M.SAMPLE_WINDOWS, False)
    full = M.structure_distance(vals, None, False, smap)
    sampled = M.structure_distance(vals, None, False, smap, corners)
    assert sampled == pytest.approx(full, rel=0.5)
    noise = np.random.default_rng(0).integers(0, 32, (240, 240, 2)).astype(np.int32)
    assert M.structure_distance(vals, None, False, noise, corners) > 2 * sampled


def test_coherent_regions_are_numbered_in_raster_order():
    ident = np.stack(np.indices((4, 6)), axis=-1).astype(np.int32)
    smap = np.concatenate([ident[:, :3], ident[:, :3]], axis=1)  # two copies side by side
    labels = M.coherent_regions(smap, wrap=False)
    assert labels.dtype == np.int32
    np.testing.assert_array_equal(labels, np.repeat([[0, 0, 0, 1, 1, 1]], 4, axis=0))
    # across the wrap the right copy continues into the left one: (0, 3) -> (0, 5), (0, 0)
    assert len(np.unique(M.coherent_regions(smap, wrap=True))) == 2


def test_synthesize_samples_its_metrics_unless_asked_for_the_full_ones(store):
    st = open_store(store)
    sampled = synthesize(store, SynthesisParams(width=40, height=40, **SMALL), name="s")
    full = synthesize(store, SynthesisParams(width=40, height=40, metrics="full", **SMALL), "f")
    assert sampled["metrics"]["sampled"] is True and full["metrics"]["sampled"] is False
    assert sampled["metrics"]["conditions_scored"] == min(st.n, M.SAMPLE_CONDITIONS)
    assert full["metrics"]["conditions_scored"] == min(st.n, 32)
    # the same tile (same seed): the sample is an estimate of the full numbers
    assert read_group(store, "synthesis/s")[0]["source_map"].tolist() == (
        read_group(store, "synthesis/f")[0]["source_map"].tolist()
    )
    for key in ("patch_coherence", "seam_error", "structure"):
        assert sampled["metrics"][key] == pytest.approx(full["metrics"][key], rel=0.5, abs=0.02)
    assert sampled["metrics"]["repetition"] == full["metrics"]["repetition"]


@pytest.mark.parametrize("wrap", [False, True])
def test_lag_sums_are_scipy_fft_s_bits(vals, wrap):
    """numpy.fft's unscaled inverse times 1 / size: the bytes scipy.fft.irfft2 gave."""
    from scipy import fft

    x = np.moveaxis(vals[:21, :17].astype(np.float64), 2, 0)
    x = x - x.mean(axis=(1, 2), keepdims=True)
    sums, _ = M._lag_sums(x, 5, wrap)
    size = x.shape[1:] if wrap else (x.shape[1] + 5, x.shape[2] + 5)
    spec = fft.rfft2(x, s=size)
    ac = fft.irfft2(spec * np.conj(spec), s=size)
    lags = np.arange(-5, 6)
    np.testing.assert_array_equal(sums, ac[:, lags[:, None] % size[0], lags[None, :] % size[1]])
