"""The patch-coherence polish ending the hybrid method: its discrete vote against a plain loop,
what it leaves alone, and what it buys on a real photograph."""

from __future__ import annotations

import numpy as np
import pytest
from test_synthesis import blob_texels, make_store
from test_synthesis_optimize import _centres, _inside
from test_synthesis_real_photographs import photo_rgb
from test_synthesis_remedy import blotches

from hdt_pipeline.store import read_group
from hdt_pipeline.synthesis import SynthesisParams
from hdt_pipeline.synthesis._optimize_kernels import nearest_proposal
from hdt_pipeline.synthesis.features import normalise
from hdt_pipeline.synthesis.metrics import patch_coherence, projected_coherence
from hdt_pipeline.synthesis.polish import RADIUS, polish
from hdt_pipeline.synthesis.seams import near_seams
from hdt_pipeline.synthesis.synthesize import run_method


@pytest.mark.parametrize("wrap", [False, True])
def test_nearest_proposal_matches_a_plain_loop(rng, wrap):
    h, w, r = 12, 13, 2
    feats = rng.standard_normal((h, w, 3)).astype(np.float32)
    nnf = _centres(rng, (7, 9), (h, w), r)
    smap = _centres(rng, (7, 9), (h, w), 0)
    active = rng.uniform(size=(7, 9)) < 0.7
    got = nearest_proposal(feats, nnf, smap, active, r, wrap)
    for y in range(7):
        for x in range(9):
            if not active[y, x]:
                assert tuple(got[y, x]) == tuple(smap[y, x])
                continue
            props = []
            for oy in range(-r, r + 1):
                for ox in range(-r, r + 1):
                    qy, qx = _inside(y + oy, 7, wrap), _inside(x + ox, 9, wrap)
                    if qy is not None and qx is not None:
                        props.append(tuple(nnf[qy, qx] - (oy, ox)))
            vals = np.array([feats[p] for p in props], np.float64)
            dist = ((vals - vals.mean(axis=0)) ** 2).sum(axis=1)
            assert tuple(got[y, x]) == props[int(np.argmin(dist))]


def _two_copies(size: int = 40) -> np.ndarray:
    """A 40 x 40 map: the left half copies exemplar (0, 0) on, the right half (20, 4) on."""
    yy, xx = np.mgrid[0:size, 0:size]
    smap = np.stack([yy, xx], axis=-1)
    right = xx >= size // 2
    smap[right, 0] = (yy[right] + 20) % 60
    smap[right, 1] = xx[right] - size // 2 + 4
    return smap.astype(np.int32)


def test_the_polish_follows_the_seams_and_lowers_the_window_error():
    feats = normalise(np.tile(blotches(), (2, 2, 1))[:60, :60], 16)
    smap = _two_copies()
    # in one iteration, texels farther than 2 r from the seam keep their source
    one = polish(feats, smap, 1, False, 0)
    far = ~near_seams(smap, 2 * RADIUS, False)
    np.testing.assert_array_equal(one[far], smap[far])
    assert np.any(one != smap)
    out = polish(feats, smap, 2, False, 0)
    assert out.min() >= 0 and out[..., 0].max() < 60 and out[..., 1].max() < 60
    before = projected_coherence(feats, smap, 10_000)
    after = projected_coherence(feats, out, 10_000)
    assert after < 0.8 * before
    # no iteration, or no seam: nothing to do
    np.testing.assert_array_equal(polish(feats, smap, 0, False, 0), smap)
    whole = np.stack(np.mgrid[0:40, 0:40], axis=-1).astype(np.int32)
    np.testing.assert_array_equal(polish(feats, whole, 2, False, 0), whole)


def test_the_polish_skips_an_exemplar_too_small_for_its_windows():
    feats = blotches()[:2, :2]
    smap = np.zeros((5, 5, 2), np.int32)
    smap[:, 2:, 1] = 1
    np.testing.assert_array_equal(polish(feats, smap, 2, False, 0), smap)


def test_the_hybrid_polish_lowers_patch_coherence_on_a_real_photograph():
    # grass, the photograph whose default tile lost to the peer on patch coherence
    exemplar = photo_rgb("grass", size=64)
    feats = normalise(exemplar, 16)
    job = {"width": 192, "height": 192, "patch": 16, "overlap": 5, "seed": 2}
    coherence, chosen = {}, {}
    for label, n in (("plain", 0), ("polished", 2)):
        smap, as_run = run_method(feats, SynthesisParams(polish=n, **job))
        coherence[label], _ = patch_coherence(exemplar, None, smap)
        chosen[label] = as_run.reuse
    assert coherence["polished"] < 0.9 * coherence["plain"]
    # the remedy judged the map before the polish: the same rung either way
    assert chosen["polished"] == chosen["plain"] > 0


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return make_store(tmp_path_factory.mktemp("polish") / "blobs.hdt", blob_texels())


def test_synthesize_cli_polishes_by_default_and_not_with_zero(hdt, store):
    maps = {}
    for name, extra in (("polished", ()), ("unpolished", ("--polish", "0"))):
        proc = hdt(
            "synthesize", store, "--size", "64", "--patch", "10", "--overlap", "3",
            "--reuse", "0.1", "--name", name, "--json", *extra,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        arrays, attrs = read_group(store, f"synthesis/{name}")
        maps[name] = arrays["source_map"]
        assert attrs["params"]["polish"] == (0 if extra else SynthesisParams().polish)
    assert np.any(maps["polished"] != maps["unpolished"])


def test_a_negative_polish_names_its_flag(hdt, store):
    proc = hdt("synthesize", store, "--size", "20", "--polish", "-1")
    assert proc.returncode == 2
    assert "--polish" in proc.stderr and proc.stderr.count("\n") == 1


def test_repetition_is_judged_on_the_map_before_the_polish():
    from benchmarks.synthesis_photos import copies_map

    feats = blotches()
    job = {"width": 80, "height": 80, "patch": 10, "overlap": 3, "seed": 1, "reuse": 0.0}
    polished, as_run = run_method(feats, SynthesisParams(**job))
    plain, _ = run_method(feats, SynthesisParams(polish=0, **job))
    assert np.any(polished != plain)
    np.testing.assert_array_equal(copies_map(feats, polished, as_run), plain)
    quilted, q_run = run_method(feats, SynthesisParams(method="quilt", **job))
    assert copies_map(feats, quilted, q_run) is quilted
