"""Importance analysis, part 1: interpolation weights and the numba kernels against plain loops."""

from __future__ import annotations

import numpy as np
import pytest

from hdt_pipeline.analysis import _kernels
from hdt_pipeline.analysis.interpolation import (
    Neighbourhood,
    idw_weights,
    interpolate_direction,
)
from hdt_pipeline.analysis.ranking import MethodInput
from hdt_pipeline.analysis.registry import ANALYSIS_METHODS
from hdt_pipeline.grids import grid
from hdt_pipeline.halfbits import HALF_NATIVE, kernel_view


# --------------------------------------------------------------------------- weights
def test_idw_query_on_a_sample_takes_all_the_weight():
    w = idw_weights(np.array([0.3, 0.0, 0.2]))
    assert w.tolist() == [0.0, 1.0, 0.0]
    both = idw_weights(np.array([0.0, 0.5, 0.0]))
    assert both.tolist() == [0.5, 0.0, 0.5]
    assert idw_weights(np.array([])).size == 0


def test_idw_weights_sum_to_one_and_favour_the_nearest(rng):
    d = rng.uniform(1e-6, 2.0, 50)
    w = idw_weights(d)
    assert np.isclose(w.sum(), 1.0)
    assert np.all(w > 0) and np.all(np.isfinite(w))
    assert np.argmax(w) == np.argmin(d)
    assert np.allclose(w * d, (w * d)[0])  # w proportional to 1 / d


@pytest.mark.parametrize("name", ["paper127", "ubo151", "coarse"])
def test_query_on_a_sample_reproduces_it_exactly(name):
    dirs = grid(f"{name}-light").lights
    for a in (0, 1, len(dirs) // 2, len(dirs) - 1):
        idx, w = interpolate_direction(dirs, dirs[a, 0], dirs[a, 1])
        assert idx.tolist() == [a] and w.tolist() == [1.0]


def test_query_off_the_samples(rng):
    dirs = grid("paper127-light").lights
    for _ in range(20):
        theta, phi = rng.uniform(0, np.radians(75)), rng.uniform(0, 2 * np.pi)
        idx, w = interpolate_direction(dirs, theta, phi)
        assert 1 <= idx.size <= 8
        assert np.isclose(w.sum(), 1.0) and np.all(np.isfinite(w)) and np.all(w > 0)
    # unavailable samples are never used
    avail = np.ones(len(dirs), bool)
    near, _ = interpolate_direction(dirs, np.radians(35), np.radians(10))
    avail[near] = False
    idx, w = interpolate_direction(dirs, np.radians(35), np.radians(10), avail)
    assert idx.size and not set(idx) & set(near)
    assert np.isclose(w.sum(), 1.0)


def _degrees(dirs, rows):
    return sorted(tuple(np.round(np.degrees(dirs[r]), 3)) for r in rows)


def test_paper127_neighbours_interior_edge_and_pole():
    g = grid("paper127-light")
    nb = Neighbourhood.from_grid(g)
    sup = nb.supports(np.ones(g.n, bool))

    def neighbours(theta, phi):
        c = g.find(0, 0, np.radians(theta), np.radians(phi))
        rows = sup.nbr[sup.indptr[c] : sup.indptr[c + 1]]
        w = sup.weight[sup.indptr[c] : sup.indptr[c + 1]] * nb.gain[c] / nb.gain[rows]
        assert np.isclose(w.sum(), 1.0, atol=1e-6) and c not in rows  # cosine ratio out
        return _degrees(g.conditions[:, 2:], rows)

    assert neighbours(40, 60) == [(30, 60), (40, 40), (40, 80), (50, 60)]
    # the edge ring has nothing beyond it: inner ring and its two ring neighbours only
    assert neighbours(70, 100) == [(60, 100), (70, 80), (70, 120)]
    # the pole: the whole first ring, all tied
    assert len(neighbours(0, 0)) == 18


def test_view_light_neighbours_vary_one_direction_at_a_time():
    g = grid("coarse")
    nb = Neighbourhood.from_grid(g)
    sup = nb.supports(np.ones(g.n, bool))
    for c in range(g.n):
        rows = sup.nbr[sup.indptr[c] : sup.indptr[c + 1]]
        same_view = g.view_index[rows] == g.view_index[c]
        same_light = g.light_index[rows] == g.light_index[c]
        assert np.all(same_view ^ same_light)  # never the condition itself, never both
        assert same_view.any() and same_light.any()
        w = sup.weight[sup.indptr[c] : sup.indptr[c + 1]] * nb.gain[c] / nb.gain[rows]
        assert np.isclose(w.sum(), 1.0, atol=1e-6)


def test_fallback_to_the_nearest_kept_condition():
    g = grid("coarse")
    nb = Neighbourhood.from_grid(g)
    alive = np.zeros(g.n, bool)
    far = g.find(np.radians(60), 0, np.radians(60), 0)
    alive[far] = True
    target = g.find(0, 0, 0, 0)
    sup = nb.supports(alive, np.array([target]))
    assert sup.fallback[target]
    # weight 1 times the cosine ratio cos(0) / cos(60 deg): the copy is cosine-corrected
    assert sup.nbr.tolist() == [far] and sup.weight.tolist() == [pytest.approx(2.0)]


# --------------------------------------------------------------------------- kernels vs loops
def _residual_reference(X, indptr, nbr, w):
    n, T = X.shape
    sad = np.zeros(n)
    sq = np.zeros(n)
    for c in range(n):
        for t in range(T):
            if indptr[c] == indptr[c + 1]:
                continue
            v = 0.0
            for j in range(indptr[c], indptr[c + 1]):
                v += float(w[j]) * float(X[nbr[j], t])
            d = v - float(X[c, t])
            sad[c] += abs(d)
            sq[c] += d * d
    return sad, sq


def test_residual_kernel_equals_plain_loops(rng):
    g = grid("coarse")
    nb = Neighbourhood.from_grid(g)
    alive = rng.random(g.n) < 0.5
    sup = nb.supports(alive, np.flatnonzero(~alive))
    X = rng.random((g.n, 700), dtype=np.float32)  # not a multiple of the sub-block
    sad = np.zeros(g.n)
    sq = np.zeros(g.n)
    energy = np.zeros(g.n)
    _kernels.residual_sums(X, sup.indptr, sup.nbr, sup.weight, sad, sq, energy)
    ref_sad, ref_sq = _residual_reference(X, sup.indptr, sup.nbr, sup.weight)
    assert np.allclose(sad, ref_sad, rtol=1e-5) and np.allclose(sq, ref_sq, rtol=1e-5)
    assert np.allclose(energy, (X.astype(np.float64) ** 2).sum(axis=1), rtol=1e-6)
    assert np.all(sad[alive] == 0)


def test_sad_table_equals_plain_loops(rng):
    V = rng.random((37, 11), dtype=np.float32)
    table = _kernels.sad_table(V)
    ref = np.abs(V[:, None, :].astype(np.float64) - V[None, :, :]).sum(axis=2)
    assert table.dtype == np.float32 and table.shape == (37, 37)
    assert np.allclose(table, ref, rtol=1e-6) and np.all(table == table.T)
    assert np.all(np.diag(table) == 0)


def _greedy_reference(X, nb):
    """Greedy by brute force: every step re-interpolates every alive condition."""
    n, T = X.shape
    alive = np.ones(n, bool)
    order = []
    for _ in range(n - 1):
        idx = np.flatnonzero(alive)
        sup = nb.supports(alive, idx)
        err = np.full(n, np.inf)
        for c in idx:
            rows = sup.nbr[sup.indptr[c] : sup.indptr[c + 1]]
            w = sup.weight[sup.indptr[c] : sup.indptr[c + 1]].astype(np.float64)
            err[c] = np.abs(w @ X[rows].astype(np.float64) - X[c]).sum() / T
        best = int(np.argmin(err))
        order.append(best)
        alive[best] = False
    order.append(int(np.flatnonzero(alive)[0]))
    return np.array(order)


@pytest.mark.parametrize("name", ["coarse-light", "coarse"])
def test_incremental_greedy_equals_brute_force(name, rng):
    g = grid(name)
    nb = Neighbourhood.from_grid(g)
    X = rng.random((g.n, 24), dtype=np.float32)
    sup = nb.supports(np.ones(g.n, bool))
    sad = np.zeros(g.n)
    _kernels.residual_sums(X, sup.indptr, sup.nbr, sup.weight, sad, np.zeros(g.n), np.zeros(g.n))
    ranking = ANALYSIS_METHODS["greedy"].run(MethodInput(sad / X.shape[1], nb, X))
    assert np.array_equal(ranking.order[::-1], _greedy_reference(X, nb))


def test_farthest_point_order_equals_plain_loops():
    g = grid("coarse")
    nb = Neighbourhood.from_grid(g)
    order = ANALYSIS_METHODS["uniform"].run(MethodInput(np.zeros(g.n), nb, None)).order
    pos = np.concatenate([nb.pv[g.view_index], nb.pl[g.light_index]], axis=1)
    ref = [0]
    assert np.allclose(pos[0], 0)  # (normal, normal) is condition 0 on named grids
    while len(ref) < g.n:
        d = np.min(((pos[:, None, :] - pos[None, ref, :]) ** 2).sum(-1), axis=1)
        d[ref] = -1
        ref.append(int(np.argmax(d)))
    assert order.tolist() == ref


def test_box_filter_equals_plain_loops(rng):
    from hdt_pipeline.analysis.streaming import downsample

    src = rng.random((3, 12, 8, 2), dtype=np.float32)
    got = downsample(src, 4)
    ref = np.zeros((3, 3, 2, 2))
    for c in range(3):
        for y in range(3):
            for x in range(2):
                ref[c, y, x] = src[c, 4 * y : 4 * y + 4, 4 * x : 4 * x + 4].mean(axis=(0, 1))
    assert got.dtype == np.float32 and np.allclose(got, ref, rtol=1e-6)
    assert downsample(src, 1) is src


@pytest.mark.skipif(not HALF_NATIVE, reason="float16 texels stay float32 without F16C")
def test_float16_texels_as_bits_give_the_float32_sums_to_the_bit(rng):
    """A float16 store's texels reach the kernels as their uint16 bits: every sum is
    the one of the same values as float32, bit for bit (pass, box filter, greedy)."""
    from hdt_pipeline.analysis.streaming import downsample

    g = grid("coarse")
    nb = Neighbourhood.from_grid(g)
    half = rng.random((g.n, 4, 4, 3), dtype=np.float32).astype(np.float16)
    single = half.astype(np.float32)
    sup = nb.supports(np.ones(g.n, bool))
    sums = {}
    for name, X in (("half", half), ("single", single)):
        out = np.zeros(g.n), np.zeros(g.n), np.zeros(g.n)
        flat = kernel_view(X.reshape(g.n, -1))
        _kernels.residual_sums(flat, sup.indptr, sup.nbr, sup.weight, *out)
        order, drop = _kernels.greedy_order(flat, out[0] / flat.shape[1], *nb.kernel_args())
        sums[name] = (*out, order, drop, downsample(X, 2))
    assert kernel_view(half).dtype == np.uint16 and kernel_view(single) is single
    for a, b in zip(sums["half"], sums["single"], strict=True):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    assert sums["half"][0].min() > 0  # the residuals are not trivially zero
