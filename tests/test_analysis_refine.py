"""The exchange refinement of a kept set: kernel against a plain reference, and what it buys."""

from __future__ import annotations

import numpy as np
import pytest
from test_analysis import shaded

from hdt_pipeline.analysis import AnalysisParams, analyze
from hdt_pipeline.analysis._exchange import MIN_GAIN
from hdt_pipeline.analysis.interpolation import Neighbourhood
from hdt_pipeline.analysis.reconstruction import reconstruction_error
from hdt_pipeline.analysis.refine import CANDIDATES, REFINE_SIDE, refine, refine_factor
from hdt_pipeline.capture import store_from_texels
from hdt_pipeline.grids import grid
from hdt_pipeline.store import open_store, read_group


def squared_errors(X: np.ndarray, nb: Neighbourhood, alive: np.ndarray) -> np.ndarray:
    """(n,) float64: each dropped condition's squared residual from the alive ones."""
    dropped = np.flatnonzero(~alive)
    sup = nb.supports(alive, dropped)
    err = np.zeros(X.shape[0])
    for c in dropped:
        a, b = sup.indptr[c], sup.indptr[c + 1]
        d = sup.weight[a:b].astype(np.float64) @ X[sup.nbr[a:b]].astype(np.float64) - X[c]
        err[c] = float(d @ d)
    return err


def reference_exchange(X, nb, kept, sweeps, candidates):
    """The refinement by its definition: every total recomputed from scratch."""
    n = X.shape[0]
    alive = np.zeros(n, bool)
    alive[kept] = True
    total = squared_errors(X, nb, alive).sum()
    totals, swaps = [total], 0
    for _ in range(sweeps):
        moved = 0
        for a in np.flatnonzero(alive):
            alive[a] = False
            err = squared_errors(X, nb, alive)
            dropped = np.flatnonzero(~alive)
            worst = dropped[np.lexsort((dropped, -err[dropped]))][:candidates]
            best, best_total = -1, total * (1 - MIN_GAIN)
            for b in worst[worst != a]:
                alive[b] = True
                t = squared_errors(X, nb, alive).sum()
                alive[b] = False
                if t < best_total:
                    best, best_total = b, t
            alive[best if best >= 0 else a] = True
            if best >= 0:
                total, moved = best_total, moved + 1
        swaps += moved
        totals.append(total)
        if moved == 0:
            break
    return np.flatnonzero(alive), np.array(totals), swaps


@pytest.mark.parametrize("grid_name,keep", [("coarse", 30), ("paper127-light", 12)])
def test_kernel_matches_the_reference(grid_name, keep, rng):
    g = grid(grid_name)
    nb = Neighbourhood.from_grid(g)
    texels = shaded(grid_name, 4, seed=3)
    texels += 0.05 * rng.random(texels.shape, dtype=np.float32)
    start = np.sort(rng.choice(g.n, keep, replace=False))
    got = refine(start, texels, nb, sweeps=3)
    X = texels.reshape(g.n, -1)
    kept, totals, swaps = reference_exchange(X, nb, start, 3, CANDIDATES)
    assert got.swaps == swaps > 0
    np.testing.assert_array_equal(got.kept, kept)
    np.testing.assert_allclose(got.totals[: totals.size], totals, rtol=1e-5)
    assert np.all(np.diff(got.totals) <= 0) and got.totals[-1] < got.totals[0]


def test_no_sweeps_or_nothing_to_move_returns_the_set(rng):
    g = grid("paper127-light")
    nb = Neighbourhood.from_grid(g)
    texels = shaded("paper127-light", 4)
    start = np.array([5, 1, 60])
    assert refine(start, texels, nb, sweeps=0).kept.tolist() == [1, 5, 60]
    every = refine(np.arange(g.n), texels, nb, sweeps=3)
    assert every.kept.tolist() == list(range(g.n)) and every.swaps == 0


def test_refinement_resolution():
    assert refine_factor((128, 128, 3), 1) == 128 // REFINE_SIDE
    assert refine_factor((64, 64, 3), 2) == 4  # a multiple of the ranking factor
    assert refine_factor((72, 48, 3), 1) == 6  # 12 x 8 texels
    assert refine_factor((8, 8, 3), 1) == 1  # already small
    assert refine_factor((67, 67, 3), 1) == 67  # a prime side: one texel per condition


def test_refined_sets_reproduce_the_btf_better(tmp_path):
    path = store_from_texels(tmp_path / "s.hdt", "paper127-light", shaded("paper127-light", 16))
    store = open_store(path)
    got = {}
    for method in ("adaptive", "greedy", "uniform"):
        summary = analyze(path, AnalysisParams(method=method, keep=24, features=4))
        arrays = read_group(path, "analysis")[0]
        got[method] = reconstruction_error(store, arrays["kept"])["rel_rmse"]
        if method != "uniform":
            unrefined = reconstruction_error(store, arrays["ranked_kept"])["rel_rmse"]
            assert got[method] < unrefined
            assert summary["refine"]["swaps"] > 0 and "refine" in summary["seconds"]
        else:
            assert summary["refine"] is None and "ranked_kept" not in arrays
    assert got["adaptive"] < got["uniform"] and got["greedy"] < got["uniform"]
