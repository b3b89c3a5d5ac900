"""The rebuild from a kept subset (analysis/reconstruction.py) against plain numpy and physics."""

from __future__ import annotations

import numpy as np
import pytest

from hdt_pipeline.analysis.interpolation import Neighbourhood
from hdt_pipeline.analysis.reconstruction import reconstruction_error
from hdt_pipeline.capture import store_from_texels
from hdt_pipeline.grids import grid, to_vector
from hdt_pipeline.store import open_store, read_conditions

GRID = "coarse"  # 19 views x 19 lights, theta up to 75 deg


def _plain_rebuild(x: np.ndarray, nb: Neighbourhood, kept: np.ndarray) -> np.ndarray:
    """(n, T) float64 rebuilt from ``kept`` with the supports' weights, in plain numpy."""
    alive = np.zeros(nb.n, bool)
    alive[kept] = True
    sup = nb.supports(alive, np.flatnonzero(~alive))
    out = x.copy()
    for c in np.flatnonzero(~alive):
        a, b = sup.indptr[c], sup.indptr[c + 1]
        out[c] = sup.weight[a:b].astype(np.float64) @ x[sup.nbr[a:b]]
    return out


@pytest.fixture(scope="module")
def kept_sets():
    n = grid(GRID).n
    rng = np.random.default_rng(7)
    # from nearly nothing kept (mostly the nearest-condition fallback) to half
    return [np.sort(rng.choice(n, size, replace=False)) for size in (3, 12, 60, n // 2)]


def test_a_lambertian_btf_is_rebuilt_exactly_from_any_kept_set(tmp_path, kept_sets):
    # captures hold cos(theta_light) times a BRDF; a constant BRDF divided out per tap,
    # blended with weights summing to 1 and multiplied by the target's cosine is exact:
    # a view / light index mix-up, a wrong gain or weights not summing to 1 break it
    g = grid(GRID)
    tex = np.random.default_rng(3).uniform(0.2, 1.0, (8, 8, 3)).astype(np.float32)
    cos_l = np.cos(g.conditions[:, 2]).astype(np.float32)
    store = open_store(
        store_from_texels(tmp_path / "lambert.hdt", GRID, cos_l[:, None, None, None] * tex)
    )
    for kept in kept_sets:
        got = reconstruction_error(store, kept)
        assert got["rel_rmse"] < 2e-3, (kept.size, got)  # float16 rounding only
    assert reconstruction_error(store, kept_sets[0])["fallback"] > 0.5


def test_the_rebuild_is_a_convex_blend_of_the_taps_brdf(kept_sets):
    # no extrapolation: in the BRDF domain (each tap divided by its light cosine)
    # every weight is in [0, 1] and they sum to 1, whatever the kept set
    nb = Neighbourhood.from_grid(grid(GRID))
    for kept in kept_sets:
        alive = np.zeros(nb.n, bool)
        alive[kept] = True
        dropped = np.flatnonzero(~alive)
        sup = nb.supports(alive, dropped)
        assert np.all(np.diff(sup.indptr)[dropped] > 0)
        tgt = np.repeat(np.arange(nb.n), np.diff(sup.indptr))
        brdf_w = sup.weight.astype(np.float64) * nb.gain[tgt] / nb.gain[sup.nbr]
        assert np.all(brdf_w > 0) and np.all(brdf_w <= 1 + 1e-6)
        np.testing.assert_allclose(np.bincount(tgt, brdf_w, nb.n)[dropped], 1.0, rtol=1e-6)
        assert alive[sup.nbr].all()


def test_the_streamed_error_is_the_plain_numpy_rebuilds(tmp_path, kept_sets):
    g = grid(GRID)
    rng = np.random.default_rng(5)
    light = to_vector(g.conditions[:, 2], g.conditions[:, 3])
    half = light + to_vector(g.conditions[:, 0], g.conditions[:, 1])
    half /= np.linalg.norm(half, axis=1, keepdims=True)
    lobe = (half[:, 2] ** 40)[:, None, None, None]  # a glossy lobe, as on the leather
    texels = light[:, 2, None, None, None] * (0.1 + lobe * rng.random((1, 8, 8, 3)))
    store = open_store(store_from_texels(tmp_path / "gloss.hdt", GRID, texels.astype(np.float32)))
    x = read_conditions(store, np.arange(store.n)).reshape(store.n, -1).astype(np.float64)
    nb = Neighbourhood.from_grid(store.grid)
    for kept in kept_sets:
        want = np.sqrt(((_plain_rebuild(x, nb, kept) - x) ** 2).sum() / (x**2).sum())
        assert reconstruction_error(store, kept, nb)["rel_rmse"] == pytest.approx(want, rel=1e-5)
