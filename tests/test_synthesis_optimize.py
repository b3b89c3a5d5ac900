"""Texture optimization (``--method optimize``): kernels against plain loops, the self-tuning
parts, determinism at any thread count, and the command line end to end."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO
from test_pipeline_run import TINY
from test_synthesis import blob_texels, make_store

from hdt_pipeline.pipeline.config import load_pipeline
from hdt_pipeline.store import read_group
from hdt_pipeline.synthesis import SynthesisParams
from hdt_pipeline.synthesis._optimize_kernels import hash_uniform, remap, search, vote
from hdt_pipeline.synthesis.metrics import score_vectors, texel_vectors
from hdt_pipeline.synthesis.optimize import (
    GUIDE_ENERGY,
    NO_MAP,
    REGULAR,
    chosen_start,
    guidance,
    match_histograms,
    regularity,
    uniformity_penalty,
)
from hdt_pipeline.synthesis.synthesize import synthesize_map


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return make_store(tmp_path_factory.mktemp("opt") / "blobs.hdt", blob_texels())


@pytest.fixture(scope="module")
def feats(store):
    return read_group(store, "analysis")[0]["features"]


def _centres(rng, shape, exemplar, r):
    h, w = exemplar
    return np.stack([rng.integers(r, h - r, shape), rng.integers(r, w - r, shape)], axis=-1).astype(
        np.int32
    )


def _inside(v, n, wrap):
    return v % n if wrap else (v if 0 <= v < n else None)


def vote_reference(feats, nnf, weight, r, wrap):
    ho, wo = nnf.shape[:2]
    out = np.zeros((ho, wo, feats.shape[2]))
    for y in range(ho):
        for x in range(wo):
            acc, ws = 0.0, 0.0
            for oy in range(-r, r + 1):
                for ox in range(-r, r + 1):
                    qy, qx = _inside(y + oy, ho, wrap), _inside(x + ox, wo, wrap)
                    if qy is None or qx is None:
                        continue
                    sy, sx = nnf[qy, qx] - (oy, ox)
                    acc = acc + weight[qy, qx] * feats[sy, sx].astype(np.float64)
                    ws += weight[qy, qx]
            out[y, x] = acc / ws
    return out


def cost_reference(target, feats, y, x, c, r, wrap):
    ho, wo = target.shape[:2]
    d = 0.0
    for oy in range(-r, r + 1):
        for ox in range(-r, r + 1):
            qy, qx = _inside(y + oy, ho, wrap), _inside(x + ox, wo, wrap)
            if qy is None or qx is None:
                continue
            diff = target[qy, qx].astype(np.float64) - feats[c[0] + oy, c[1] + ox]
            d += float(diff @ diff)
    return d


@pytest.mark.parametrize("wrap", [False, True])
def test_vote_matches_a_plain_loop(rng, wrap):
    feats = rng.standard_normal((12, 14, 3)).astype(np.float32)
    nnf = _centres(rng, (7, 9), (12, 14), 2)
    weight = rng.uniform(0.5, 2.0, (7, 9))
    got = vote(feats, nnf, weight, 2, wrap)
    np.testing.assert_allclose(got, vote_reference(feats, nnf, weight, 2, wrap), rtol=1e-5)


@pytest.mark.parametrize("wrap", [False, True])
def test_search_without_samples_is_propagation(rng, wrap):
    # with no random samples, each texel keeps the cheapest of its own centre and
    # its 4 neighbours' centres shifted back (those that stay valid), Jacobi style
    h, w, r = 10, 11, 1
    feats = rng.standard_normal((h, w, 2)).astype(np.float32)
    target = rng.standard_normal((6, 7, 2)).astype(np.float32)
    nnf = _centres(rng, (6, 7), (h, w), r)
    penalty = rng.uniform(0, 0.5, (h, w))
    cell, spread = 4, 0.3
    nearby = rng.integers(0, 3, (2, 2, h, w)).astype(np.float32)
    active = rng.uniform(size=(6, 7)) < 0.8
    got, cost = search(
        target, NO_MAP, feats, nnf, penalty, nearby, cell, spread, r, wrap, 0, 0, active
    )
    for y in range(6):
        for x in range(7):
            if not active[y, x]:  # left as it was
                assert tuple(got[y, x]) == tuple(nnf[y, x]) and cost[y, x] == 0.0
                continue
            cands = [tuple(nnf[y, x])]
            for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                qy, qx = _inside(y + dy, 6, wrap), _inside(x + dx, 7, wrap)
                if qy is None or qx is None:
                    continue
                c = (nnf[qy, qx, 0] - dy, nnf[qy, qx, 1] - dx)
                if r <= c[0] <= h - 1 - r and r <= c[1] <= w - 1 - r:
                    cands.append(c)
            own = tuple(nnf[y, x])
            costs = [
                penalty[c]
                + spread * (nearby[y // cell, x // cell, c[0], c[1]] - (c == own))
                + cost_reference(target, feats, y, x, c, r, wrap)
                for c in cands
            ]
            best = int(np.argmin(costs))
            assert tuple(got[y, x]) == cands[best]
            assert cost[y, x] == pytest.approx(costs[best], rel=1e-5)


def test_random_samples_only_improve_and_stay_valid(rng):
    feats = rng.standard_normal((16, 16, 2)).astype(np.float32)
    target = rng.standard_normal((8, 8, 2)).astype(np.float32)
    nnf = _centres(rng, (8, 8), (16, 16), 2)
    zero = np.zeros((16, 16))
    none = np.zeros((1, 1, 16, 16), np.float32)
    every = np.ones((8, 8), np.bool_)
    _, plain = search(target, NO_MAP, feats, nnf, zero, none, 8, 0.0, 2, False, 3, 0, every)
    got, sampled = search(target, NO_MAP, feats, nnf, zero, none, 8, 0.0, 2, False, 3, 8, every)
    assert np.all(sampled <= plain + 1e-9) and np.any(sampled < plain)
    assert got.min() >= 2 and got.max() <= 13


def test_remap_is_interp_per_channel(rng):
    vals = rng.standard_normal((500, 3)).astype(np.float32) * 2
    xp = np.sort(rng.standard_normal((17, 3)), axis=0)
    fp = np.sort(rng.standard_normal((17, 3)), axis=0)
    got = remap(vals, xp, fp)
    for c in range(3):
        np.testing.assert_allclose(got[:, c], np.interp(vals[:, c], xp[:, c], fp[:, c]), atol=1e-5)


def test_hash_is_deterministic_and_spread():
    a = [hash_uniform(7, i, 3) for i in range(2000)]
    assert a == [hash_uniform(7, i, 3) for i in range(2000)]
    assert len(set(a)) == 2000 and min(a) >= 0 and max(a) < 2**31
    assert hash_uniform(8, 0, 3) != a[0]


def test_histogram_matching_gives_the_exemplar_distribution(rng):
    ex = rng.gamma(2.0, 1.0, (40, 40, 2)).astype(np.float32)
    target = (0.3 * rng.standard_normal((64, 64, 2))).astype(np.float32)
    got = match_histograms(target, ex)
    for c in range(2):
        q = np.linspace(0.05, 0.95, 10)
        np.testing.assert_allclose(
            np.quantile(got[..., c], q), np.quantile(ex[..., c], q), rtol=0.05, atol=0.05
        )
    # the order of the target's values is kept (a monotone map)
    order = np.argsort(target[..., 0].ravel())
    assert np.all(np.diff(got[..., 0].ravel()[order]) >= 0)


def test_guidance_is_a_signed_distance_with_its_energy_share():
    yy, xx = np.mgrid[0:64, 0:64]
    feats = np.zeros((64, 64, 2), np.float32)
    feats[..., 0] = np.where((yy // 16 + xx // 16) % 2 == 0, 1.0, -1.0)
    g = guidance(feats)[..., 0]
    assert g.shape == (64, 64)
    assert float(np.mean(g**2)) == pytest.approx(GUIDE_ENERGY, rel=1e-3)
    # deepest inside the squares, near zero on their borders
    assert abs(g[8, 8]) > 3 * abs(g[8, 15])


def test_uniformity_penalty_marks_over_used_texels():
    nnf = np.full((20, 20, 2), 5, np.int32)  # every patch at one centre
    pen = uniformity_penalty(nnf, (16, 16), 1, 1.0)
    assert pen[5, 5] == pen.max() > 0
    assert pen[12, 12] == 0.0
    spread = np.stack(np.meshgrid(np.arange(1, 15), np.arange(1, 15), indexing="ij"), -1)
    assert uniformity_penalty(spread.astype(np.int32), (16, 16), 1, 1.0).max() < pen.max() / 10


def test_uniformity_spreads_the_exemplar_use(feats):
    base = {"width": 64, "height": 64, "method": "optimize", "seed": 1, "patch_radius": 2}
    counts = []
    for u in (0.0, 0.05):
        smap = synthesize_map(feats, SynthesisParams(**base, uniformity=u))
        flat = smap[..., 0].astype(np.int64) * feats.shape[1] + smap[..., 1]
        # concentration of the use: the sum of squared use counts (the largest count alone
        # moves by one texel either way since the quilted start spreads its sources too)
        counts.append(int(np.sum(np.bincount(flat.ravel()) ** 2)))
    assert counts[1] < counts[0]


def test_start_follows_the_exemplar_regularity(rng):
    yy, xx = np.mgrid[0:64, 0:64]
    periodic = np.stack([np.sin(2 * np.pi * xx / 16) + np.sin(2 * np.pi * yy / 16)] * 2, -1)
    noise = rng.standard_normal((64, 64, 2))
    assert regularity(periodic) > REGULAR > regularity(noise)
    p = SynthesisParams(method="optimize")
    assert chosen_start(periodic, p) == "quilt" and chosen_start(noise, p) == "random"
    assert chosen_start(noise, SynthesisParams(method="optimize", start="quilt")) == "quilt"


@pytest.mark.parametrize("start", ["random", "quilt"])
def test_optimize_beats_a_random_map(feats, start):
    vals = texel_vectors(blob_texels())
    p = SynthesisParams(width=64, height=64, method="optimize", seed=2, start=start)
    smap = synthesize_map(feats, p)
    rng = np.random.default_rng(0)
    noise = np.stack([rng.integers(0, 32, (64, 64)), rng.integers(0, 32, (64, 64))], -1)
    ours = score_vectors(vals, smap, False)
    rand = score_vectors(vals, noise.astype(np.int32), False)
    for m in ("patch_coherence", "seam_error"):
        assert ours[m] < 0.5 * rand[m], (m, ours[m], rand[m])


_DETERMINISM = """
import hashlib, sys
import numpy as np
from hdt_pipeline.synthesis.synthesize import synthesize_map
from hdt_pipeline.synthesis import SynthesisParams
feats = np.load(sys.argv[1])
for start, tileable in (("random", False), ("quilt", True)):
    p = SynthesisParams(width=70, height=52, method="optimize", seed=5, start=start,
                        tileable=tileable, patch=12, overlap=4)
    print(start, hashlib.sha256(synthesize_map(feats, p).tobytes()).hexdigest())
"""


def test_optimize_byte_identical_across_thread_counts(feats, tmp_path):
    np.save(tmp_path / "f.npy", feats)
    outs = []
    for threads in ("1", "2"):
        env = dict(os.environ)
        for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
            env[var] = threads
        proc = subprocess.run(
            [sys.executable, "-c", _DETERMINISM, str(tmp_path / "f.npy")],
            capture_output=True,
            text=True,
            env=env,
            check=True,
        )
        outs.append(proc.stdout)
    assert len(set(outs[0].splitlines())) == 2
    assert outs[0] == outs[1]


def test_synthesize_cli_runs_optimize(hdt, store):
    proc = hdt(
        "synthesize", store, "--size", "40x30", "--method", "optimize", "--iterations", "2",
        "--start", "random", "--name", "opt", "--json",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["method"] == "optimize" and summary["size"] == [40, 30]
    arrays, attrs = read_group(store, "synthesis/opt")
    smap = arrays["source_map"]
    assert smap.shape == (30, 40, 2) and smap.min() >= 0 and smap.max() < 32
    assert attrs["params"]["iterations"] == 2 and attrs["params"]["start"] == "random"


def test_bad_start_names_its_flag(hdt, store):
    proc = hdt("synthesize", store, "--size", "20", "--method", "optimize", "--start", "sideways")
    assert proc.returncode == 2
    assert "--start" in proc.stderr and proc.stderr.count("\n") == 1


def test_pipeline_file_plans_optimize(tmp_path):
    shutil.copyfile(REPO / "examples" / "meshes" / "cushion.obj", tmp_path / "cushion.obj")
    pipeline = tmp_path / "opt.toml"
    pipeline.write_text(TINY.replace('method = "quilt"', 'method = "optimize"'))
    plan = load_pipeline(pipeline)
    assert plan.stage("towel/synthesize").params["method"] == "optimize"
