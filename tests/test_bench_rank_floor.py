"""The exact rank-K floor (benchmarks/rank_floor.py) is the dense SVD's, and below the sketch's."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import formats, rank_floor
from hdt_pipeline.capture import capture_store
from hdt_pipeline.formats import factorize
from hdt_pipeline.formats.ubo2014_writer import fmf_rows
from hdt_pipeline.store import open_store, read_conditions

K = 12


def _dense_errors(m: np.ndarray) -> np.ndarray:
    """(K + 1,) relative error of the truncated SVD of ``m`` (rows x texels) at rank 0..K,
    from its rebuilt truncations, not from the singular values."""
    u, s, vt = np.linalg.svd(m, full_matrices=False)
    total = np.linalg.norm(m)
    return np.array([np.linalg.norm(m - (u[:, :k] * s[:k]) @ vt[:k]) / total for k in range(K + 1)])


def _check(read, n: int, h: int, w: int, c: int) -> None:
    """The spectrum of a source of (n, h, w, c) float32 against numpy's dense SVD and the
    randomized sketch, every K up to :data:`K`."""
    spec = rank_floor.spectrum(read, n, h * w, c, K, block=7)
    a = read(0, n).astype(np.float64).reshape(n, h * w, c)
    for ch in range(c):
        dense = np.linalg.svd(a[:, :, ch], compute_uv=False)[:K]
        np.testing.assert_allclose(spec.s[ch], dense, rtol=1e-9)
    stacked = np.moveaxis(a, 2, 1).reshape(n * c, h * w)
    np.testing.assert_allclose(spec.s_fmf, np.linalg.svd(stacked, compute_uv=False)[:K], rtol=1e-9)
    np.testing.assert_allclose(spec.norm2, (a**2).sum(axis=(0, 1)), rtol=1e-12)
    # the FMF floor is the stacked matrix's rebuilt truncation error
    np.testing.assert_allclose([spec.fmf_floor(k) for k in range(K + 1)], _dense_errors(stacked))
    # DFMF: the channels' rebuilt truncation errors combined
    per = np.array([_dense_errors(a[:, :, ch]) ** 2 * (a[:, :, ch] ** 2).sum() for ch in range(c)])
    want = np.sqrt(per.sum(axis=0) / (a**2).sum())
    np.testing.assert_allclose([spec.floor((k,) * c) for k in range(K + 1)], want)
    sk = factorize.sketch(read, n, h * w, c, K + 2, block=5)
    sk_fmf = factorize.sketch(fmf_rows(read, c), n * c, h * w, 1, K + 2, block=5 * c)
    for k in range(1, K + 1):
        assert spec.floor((k,) * c) <= formats._svd_error(sk, k) * (1 + 1e-12)
        assert spec.fmf_floor(k) <= formats._svd_error(sk_fmf, k) * (1 + 1e-12)
        # the best split of 3 K components is at least as good as K in every channel
        assert spec.floor(spec.best_split(c * k)) <= spec.floor((k,) * c) * (1 + 1e-12)
        assert sum(spec.best_split(c * k)) == c * k


def test_floor_low_rank_plus_noise(rng):
    n, h, w, c = 90, 6, 8, 3
    low = rng.standard_normal((n, 5)) @ rng.standard_normal((5, h * w * c))
    data = (low + 0.05 * rng.standard_normal(low.shape)).reshape(n, h, w, c).astype(np.float32)
    _check(lambda a, b: data[a:b], n, h, w, c)


def test_floor_procedural_store(tmp_path):
    st = open_store(capture_store(tmp_path / "leather.hdt", "leather", "coarse", 12))
    h, w, c = st.shape
    _check(lambda a, b: read_conditions(st, np.arange(a, b)), st.n, h, w, c)


def test_floor_at_goal_is_the_largest_k_within_the_ratio():
    s = np.array([[4.0, 2.0, 1.0, 0.5], [3.0, 2.5, 0.2, 0.1], [1.0, 0.9, 0.8, 0.7]])
    spec = rank_floor.Spectrum(s=s, s_fmf=np.array([5.0, 3.0, 2.0, 1.0]), norm2=np.full(3, 30.0))
    calls = []

    def ratio(k, layout):  # bytes grow with the components kept, FMF's more slowly
        calls.append(layout)
        kept = k * 3 if isinstance(k, int) and layout == "rgb" else np.sum(k)
        return formats.GOAL_RATIO * 7.5 / (kept + (1.5 if layout == "rgb" else 0.5))

    got = formats._floor_at_goal(spec, ratio)
    assert got["dfmf"][0] == 2 and got["dfmf"][1] >= formats.GOAL_RATIO  # 3 * 2 <= 6
    assert got["dfmf"][2] == pytest.approx(spec.floor((2, 2, 2)))
    # split: 6 components, the 6 largest values 4, 3, 2.5, 2, 1, 1 -> (3, 2, 1)
    assert got["dfmf split"][0] == (3, 2, 1) and got["dfmf split"][2] < got["dfmf"][2]
    assert got["fmf"][0] == 4 and got["fmf"][2] == pytest.approx(spec.fmf_floor(4))
    assert {"rgb", "fmf"} == set(calls)
    none = formats._floor_at_goal(spec, lambda k, layout: 1.0)
    assert none["fmf"] == (0, None, 1.0) and none["dfmf split"] == ((0, 0, 0), None, 1.0)
