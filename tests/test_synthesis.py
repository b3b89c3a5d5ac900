"""Synthesis end to end on small stores built here: maps, sizes, tiling, determinism."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import thread_env
from scipy import ndimage
from test_synthesis_remedy import JOB, blotches

from hdt_pipeline.capture import store_from_texels
from hdt_pipeline.errors import ParameterError, StoreError
from hdt_pipeline.grids import grid
from hdt_pipeline.schemas import validate
from hdt_pipeline.store import check_store, open_store, read_group, write_group
from hdt_pipeline.synthesis import SYNTHESIS_METHODS, SynthesisParams, remedy, synthesize
from hdt_pipeline.synthesis.features import normalise, principal_components
from hdt_pipeline.synthesis.metrics import (
    coherent_regions,
    edge_continuity,
    repetition,
    score_vectors,
    seam_profile,
    structure_distance,
    texel_vectors,
)
from hdt_pipeline.synthesis.overlap import OverlapSearch
from hdt_pipeline.synthesis.pixel import k_coherence
from hdt_pipeline.synthesis.quilt import axis_layout, reuse_penalty
from hdt_pipeline.synthesis.synthesize import synthesize_map
from hdt_pipeline.tiles import gather, tile_conditions

SMALL = {"patch": 12, "overlap": 4}


def blob_texels(size: int = 32, n: int = 6, seed: int = 3) -> np.ndarray:
    """A tiny BTF with macro structure: jittered blobs on a grid over fine noise.

    Returns (n, size, size, 3) float32; each condition shades a height field
    from another light direction.
    """
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64)
    height = 0.2 * rng.random((size, size))
    cell = size // 4
    for cy in range(cell // 2, size, cell):
        for cx in range(cell // 2, size, cell):
            jy, jx = rng.uniform(-1.5, 1.5, 2)
            height += np.exp(-((yy - cy - jy) ** 2 + (xx - cx - jx) ** 2) / (0.1 * cell**2))
    gy, gx = np.gradient(height)
    out = []
    for k in range(n):
        a = 2 * np.pi * k / n
        shade = 0.5 + 0.5 * height + 0.8 * (np.cos(a) * gx + np.sin(a) * gy)
        out.append(np.stack([shade, 0.8 * shade, 0.5 + 0.2 * height], axis=-1))
    return np.clip(np.asarray(out), 0.0, None).astype(np.float32)


def make_store(path: Path, texels: np.ndarray, analysis: bool = True, k: int = 6) -> Path:
    """A store of these texels (conditions from the coarse light grid) and its analysis group."""
    n, h, w, c = texels.shape
    store_from_texels(path, grid("coarse-light").conditions[:n], texels)
    if analysis:
        rows = texel_vectors(texels).reshape(h * w, n * c)
        feats = principal_components(rows, k).reshape(h, w, -1)
        write_group(path, "analysis", {"features": feats}, {"schema": "test"})
    return path


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    return make_store(tmp_path_factory.mktemp("syn") / "blobs.hdt", blob_texels())


@pytest.fixture(scope="module")
def feats(store) -> np.ndarray:
    arrays, _ = read_group(store, "analysis")
    return arrays["features"]


METHODS = ("pixel", "quilt", "hybrid", "optimize")


def test_registry_holds_every_method():
    assert SYNTHESIS_METHODS.names == METHODS
    assert SYNTHESIS_METHODS.with_capability("patches") == ("quilt", "hybrid")


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("size", [(37, 29), (12, 12), (61, 50)])
def test_any_size_gives_an_in_range_map(feats, method, size):
    w, h = size
    smap = synthesize_map(feats, SynthesisParams(width=w, height=h, method=method, **SMALL))
    assert smap.shape == (h, w, 2) and smap.dtype == np.int32
    assert smap[..., 0].min() >= 0 and smap[..., 0].max() < feats.shape[0]
    assert smap[..., 1].min() >= 0 and smap[..., 1].max() < feats.shape[1]


@pytest.mark.parametrize(
    "length,wrap,shift",
    [(37, False, 0), (64, False, 0), (12, False, 0), (37, True, 0), (37, False, 3), (64, True, 7)],
)
def test_axis_layout_covers_the_output(length, wrap, shift):
    lay = axis_layout(length, 12, 4, wrap, shift)
    assert lay.canvas >= length
    covered = np.zeros(lay.canvas, bool)
    for s0 in lay.starts:
        covered[(s0 + np.arange(12)) % lay.canvas] = True
    assert covered[:length].all()
    assert np.all(np.diff(lay.starts) > 0) and np.all(lay.before[1:] >= 4)
    if wrap:
        assert lay.canvas == length and lay.after[-1] >= 4
        assert lay.before[1:].max() + lay.after[-1] <= 12
        assert lay.starts[0] == shift
    else:
        assert lay.starts[0] == 0 and (shift == 0 or lay.starts[1] == shift)


def test_reuse_penalty_is_the_shared_window_area(rng):
    sources = rng.integers(0, 20, (5, 2))
    got = reuse_penalty(sources, (20, 20), 6)
    want = np.zeros((20, 20))
    for qy in range(20):
        for qx in range(20):
            for sy, sx in sources:
                a = np.zeros((30, 30), bool)
                b = np.zeros((30, 30), bool)
                a[qy : qy + 6, qx : qx + 6] = True
                b[sy : sy + 6, sx : sx + 6] = True
                want[qy, qx] += (a & b).sum() / 36
    np.testing.assert_allclose(got, want)


def _nearby_duplicates(smap: np.ndarray, cell: int) -> int:
    """Texels of each ``cell x cell`` block whose source another texel of the block shares."""
    keys = smap[..., 0].astype(np.int64) * 1000 + smap[..., 1]
    h, w = keys.shape
    blocks = keys.reshape(h // cell, cell, w // cell, cell).swapaxes(1, 2).reshape(-1, cell**2)
    return sum(b.size - np.unique(b).size for b in blocks)


@pytest.mark.parametrize("seed", [0, 1])
def test_reuse_cost_spreads_the_sources_of_nearby_patches(feats, seed):
    base = {"width": 96, "height": 96, "method": "quilt", "seed": seed, **SMALL}
    plain = synthesize_map(feats, SynthesisParams(**base, reuse=0.0))
    spread = synthesize_map(feats, SynthesisParams(**base, reuse=0.3))
    # within one exemplar side (32), fewer output texels show the same exemplar texel
    assert _nearby_duplicates(spread, 32) < 0.85 * _nearby_duplicates(plain, 32)


def test_patch_interiors_are_exemplar_copies(feats):
    smap = synthesize_map(feats, SynthesisParams(width=40, height=40, method="quilt", **SMALL))
    # the first patch is copied whole (nothing overlaps its top-left corner)
    corner = smap[:4, :4].astype(int)
    np.testing.assert_array_equal(corner - corner[0, 0], np.indices((4, 4)).transpose(1, 2, 0))


@pytest.mark.parametrize("method", METHODS)
def test_tileable_tile_has_no_wrap_seam(store, method):
    tex = blob_texels()
    vals = texel_vectors(tex)
    arrays, _ = read_group(store, "analysis")
    base = {"width": 48, "height": 40, "method": method, "seed": 2, **SMALL}
    plain = synthesize_map(arrays["features"], SynthesisParams(**base))
    tiled = synthesize_map(arrays["features"], SynthesisParams(**base, tileable=True))
    for smap, wrap_ok in ((tiled, True), (plain, False)):
        cols, rows = seam_profile(vals, smap)
        interior = max(cols[:-1].max(), rows[:-1].max())
        wrap = max(cols[-1], rows[-1])
        if wrap_ok:
            assert wrap <= interior, (method, wrap, interior)
        else:  # the same check fails on a tile that was not made tileable
            assert wrap > np.median(np.concatenate([cols[:-1], rows[:-1]])), (method, wrap)


def test_quilt_keeps_macro_structure_better_than_noise(feats):
    tex = blob_texels()
    vals = texel_vectors(tex)
    smap = synthesize_map(feats, SynthesisParams(width=64, height=64, method="quilt", **SMALL))
    rng = np.random.default_rng(0)
    noise = np.stack([rng.integers(0, 32, (64, 64)), rng.integers(0, 32, (64, 64))], -1)
    quilt_d = structure_distance(vals, gather(vals, smap), wrap=False)
    noise_d = structure_distance(vals, gather(vals, noise), wrap=False)
    assert quilt_d < 0.5 * noise_d


@pytest.mark.parametrize("method", METHODS)
def test_seed_changes_the_tile_and_repeats(feats, method):
    p = {"width": 30, "height": 30, "method": method, **SMALL}
    a = synthesize_map(feats, SynthesisParams(**p, seed=1))
    b = synthesize_map(feats, SynthesisParams(**p, seed=1))
    c = synthesize_map(feats, SynthesisParams(**p, seed=2))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


_DETERMINISM = """
import hashlib, sys
import numpy as np
from hdt_pipeline.synthesis.synthesize import synthesize_map
from hdt_pipeline.synthesis import SynthesisParams
from hdt_pipeline.synthesis.quilt import place_patches
from hdt_pipeline.synthesis.remedy import remedied
small, big, blotchy = (np.load(a) for a in sys.argv[1:4])
spread = {"reuse": 0.3, "jitter": True}
jobs = [(small, 12, "pixel", False, {}), (small, 12, "pixel", True, {}),
        (small, 12, "hybrid", True, {}), (big, 16, "quilt", False, {}),
        (big, 16, "hybrid", True, {}), (big, 16, "hybrid", True, spread)]
for feats, patch, method, tileable, extra in jobs:
    p = SynthesisParams(width=48, height=44, method=method, seed=5, tileable=tileable,
                        patch=patch, overlap=4, **extra)
    print(method, tileable, hashlib.sha256(synthesize_map(feats, p).tobytes()).hexdigest())
# the automatic remedy at work (a reuse cost chosen): the same bytes at any thread count
p = SynthesisParams(width=80, height=80, method="hybrid", seed=1, patch=10, overlap=3)
reuse = remedied(blotchy, p, place_patches)[2]
print("auto", reuse, hashlib.sha256(synthesize_map(blotchy, p).tobytes()).hexdigest())
"""


def test_byte_identical_across_thread_counts(feats, tmp_path):
    # the 64 x 64 exemplar makes the overlap search take its FFT path
    big = np.tile(feats, (2, 2, 1)) + np.random.default_rng(0).normal(0, 0.1, (64, 64, 1))
    assert OverlapSearch(big, 16).use_fft(16 * 4 * 2)
    assert not OverlapSearch(feats, 12).use_fft(12 * 4 * 2)
    np.save(tmp_path / "f.npy", feats)
    np.save(tmp_path / "big.npy", big.astype(np.float32))
    np.save(tmp_path / "blotchy.npy", blotches())
    outs = []
    for threads in ("1", "2"):
        env = {**os.environ, **thread_env(threads)}
        proc = subprocess.run(
            [
                sys.executable,
                "-c",
                _DETERMINISM,
                str(tmp_path / "f.npy"),
                str(tmp_path / "big.npy"),
                str(tmp_path / "blotchy.npy"),
            ],
            capture_output=True,
            text=True,
            env=env,
            check=True,
        )
        outs.append(proc.stdout)
    lines = outs[0].splitlines()
    assert len(set(lines)) == 7
    assert float(lines[-1].split()[1]) > 0  # the remedy engaged
    assert outs[0] == outs[1]


def test_synthesize_writes_a_valid_group(store):
    p = SynthesisParams(width=45, height=33, method="hybrid", seed=4, **SMALL)
    summary = synthesize(store, p, name="h1")
    assert summary["group"] == "synthesis/h1"
    json.dumps(summary)
    arrays, attrs = read_group(store, "synthesis/h1")
    assert arrays["source_map"].shape == (33, 45, 2)
    validate(attrs, "synthesis", store)
    assert attrs["provenance"]["stage"] == "synthesize"
    assert attrs["params"]["method"] == "hybrid"
    for key in ("patch_coherence", "seam_error", "structure"):
        assert 0.0 <= attrs["metrics"][key] == summary["metrics"][key]
    assert check_store(store) == []
    tile = tile_conditions(open_store(store), "h1", [0, 5])
    assert tile.shape == (2, 33, 45, 3)


def test_missing_analysis_is_a_store_error(tmp_path):
    bare = make_store(tmp_path / "bare.hdt", blob_texels(n=2), analysis=False)
    with pytest.raises(StoreError, match="hdt analyze"):
        synthesize(bare, SynthesisParams(width=16, height=16, **SMALL))
    assert not (bare / "synthesis").exists()


def test_patch_larger_than_exemplar_is_rejected(store):
    with pytest.raises(ParameterError, match="patch"):
        synthesize(store, SynthesisParams(width=64, height=64, patch=40, overlap=8))


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"overlap": 12}, "overlap"),
        ({"method": "magic"}, "method"),
        ({"width": 0}, "width"),
        ({"tileable": True, "width": 14}, "width"),
        ({"threshold": -1.0}, "threshold"),
        ({"coherence": -0.1}, "coherence"),
        ({"coherence": 5.0}, "coherence"),
    ],
)
def test_bad_parameters_name_their_field(kwargs, field):
    with pytest.raises(ParameterError) as err:
        SynthesisParams(**{**SMALL, **kwargs})
    assert err.value.field == field and err.value.file is None


def test_features_are_normalised_and_reduced(rng):
    raw = rng.normal(3.0, 5.0, size=(10, 12, 20)).astype(np.float32)
    f = normalise(raw, 8)
    assert f.shape == (10, 12, 8) and f.dtype == np.float32
    flat = f.reshape(-1, 8).astype(np.float64)
    assert np.mean(np.sum(flat**2, axis=1)) == pytest.approx(1.0, rel=1e-4)
    np.testing.assert_allclose(flat.mean(axis=0), 0.0, atol=1e-5)


def test_metrics_are_zero_for_the_exemplar_and_high_for_noise():
    vals = texel_vectors(blob_texels())
    ident = np.stack(np.indices((32, 32)), axis=-1).astype(np.int32)
    m = score_vectors(vals, ident, wrap=False)
    assert m["patch_coherence"] == 0.0 and m["seam_error"] == 0.0
    assert m["structure"] == pytest.approx(0.0, abs=1e-9)
    rng = np.random.default_rng(1)
    noise = np.stack([rng.integers(0, 32, (40, 40)), rng.integers(0, 32, (40, 40))], -1)
    bad = score_vectors(vals, noise.astype(np.int32), wrap=False)
    assert bad["patch_coherence"] > 0.2 and bad["seam_error"] > 0.2 and bad["structure"] > 0.1


def periodic_texels(size: int = 48, period: int = 8, seed: int = 0) -> np.ndarray:
    """An exactly periodic (size, size, 3) float32 texture: one random cell, tiled."""
    cell = np.random.default_rng(seed).random((period, period, 3))
    reps = -(-size // period)
    return np.tile(cell, (reps, reps, 1))[:size, :size].astype(np.float32)


def test_k_coherence_names_interior_texels_only():
    feats = periodic_texels(size=24, period=6)
    kcoh = k_coherence(feats, 4, 2)
    rows, cols = np.divmod(kcoh.astype(int), 24)
    assert rows.min() >= 2 and rows.max() <= 21 and cols.min() >= 2 and cols.max() <= 21
    assert not np.any(kcoh == np.arange(24 * 24).reshape(24, 24, 1))
    # on a periodic texture the nearest neighbourhoods of interior texels (whose
    # own neighbourhood is not edge-clamped) are the same texel a period away
    r, c = np.indices((24, 24))
    inner = (slice(2, 22), slice(2, 22))
    assert np.all((rows - r[..., None])[inner] % 6 == 0)
    assert np.all((cols - c[..., None])[inner] % 6 == 0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pixel_reproduces_a_periodic_texture_without_seams(seed):
    # k-coherent runs cross the exemplar border by jumping a whole period:
    # every jump of the source map then costs nothing
    vals = periodic_texels()
    smap = synthesize_map(vals, SynthesisParams(width=96, height=96, method="pixel", seed=seed))
    m = score_vectors(vals, smap, wrap=False)
    assert m["seam_error"] == 0.0 and m["patch_coherence"] == 0.0


def test_coherence_preference_grows_longer_runs():
    # a periodic texture with noise: look-alike texels a period away are never
    # exact copies, so every jump costs; the preference must cut the jumps
    # (longer verbatim runs) and with them the seam error
    default = SynthesisParams().coherence
    out = {}
    for c in (0.0, default):
        jumps, seams = [], []
        for seed in range(3):
            noise = np.random.default_rng(seed).normal(0.0, 0.05, (48, 48, 3))
            vals = (periodic_texels() + noise).astype(np.float32)
            p = SynthesisParams(width=96, height=96, method="pixel", seed=seed, coherence=c)
            smap = synthesize_map(vals, p)
            cont, valid = edge_continuity(smap, wrap=False)
            jumps.append(1.0 - cont[valid].mean())
            seams.append(score_vectors(vals, smap, wrap=False)["seam_error"])
        out[c] = np.array(jumps), np.mean(seams)
    assert default > 0.0
    assert np.all(out[default][0] < 0.85 * out[0.0][0])
    assert out[default][1] < out[0.0][1]


def ref_regions(smap: np.ndarray, wrap: bool) -> np.ndarray:
    """Flood fill over continuous 4-neighbour edges; labels in first-visit raster order."""
    ho, wo = smap.shape[:2]
    labels = np.full((ho, wo), -1)
    n = 0
    for y0 in range(ho):
        for x0 in range(wo):
            if labels[y0, x0] >= 0:
                continue
            labels[y0, x0] = n
            stack = [(y0, x0)]
            while stack:
                y, x = stack.pop()
                for dy, dx in ((0, 1), (1, 0), (0, -1), (-1, 0)):
                    qy, qx = y + dy, x + dx
                    if wrap:
                        qy, qx = qy % ho, qx % wo
                    elif not (0 <= qy < ho and 0 <= qx < wo):
                        continue
                    a, b = ((y, x), (qy, qx)) if dy + dx > 0 else ((qy, qx), (y, x))
                    step = np.array([max(dy, -dy), max(dx, -dx)])
                    if labels[qy, qx] < 0 and np.array_equal(smap[b], smap[a] + step):
                        labels[qy, qx] = n
                        stack.append((qy, qx))
            n += 1
    return labels


@pytest.mark.parametrize("wrap", [False, True])
def test_coherent_regions_match_flood_fill(rng, wrap):
    # blocks of copies with a few jumps, so that regions are large and irregular
    base = np.stack(np.indices((14, 11)), axis=-1)
    smap = base + rng.integers(0, 2, (14, 11, 1)) * np.array([3, 5])
    smap[rng.random((14, 11)) < 0.1] = rng.integers(0, 20, 2)
    smap = smap.astype(np.int32)
    got, want = coherent_regions(smap, wrap), ref_regions(smap, wrap)
    # the same partition, whatever the label numbers
    pairs = set(zip(got.ravel().tolist(), want.ravel().tolist(), strict=True))
    assert len(pairs) == len(np.unique(got)) == len(np.unique(want))


def test_repetition_sees_verbatim_copies():
    ident = np.stack(np.indices((32, 32)), axis=-1).astype(np.int32)
    assert repetition(ident, (32, 32), wrap=False) == 1.0
    tiled = np.concatenate([ident, ident], axis=1)  # two whole copies side by side
    assert repetition(tiled, (32, 32), wrap=False) == 1.0
    quarter = np.tile(ident[:8, :8], (4, 4, 1))  # copies of 1/16 of the exemplar
    assert repetition(quarter, (32, 32), wrap=False) == 0.0
    rng = np.random.default_rng(1)
    noise = np.stack([rng.integers(0, 32, (40, 40)), rng.integers(0, 32, (40, 40))], -1)
    assert repetition(noise.astype(np.int32), (32, 32), wrap=False) == 0.0


def test_the_synthesis_group_records_the_parameters_as_run(tmp_path):
    """The reuse the remedy chose is in the group's params (the provenance keeps the
    request); synthesizing again with those params gives the same map."""
    rng = np.random.default_rng(1)
    noise = ndimage.gaussian_filter(rng.normal(size=(2, 40, 40, 3)), (0, 2, 2, 0), mode="wrap")
    store = make_store(tmp_path / "blotches.hdt", (1.0 + 0.3 * noise).astype(np.float32))
    synthesize(store, SynthesisParams(method="quilt", seed=0, **JOB), name="auto")
    arrays, attrs = read_group(store, "synthesis/auto")
    assert attrs["provenance"]["params"]["reuse"] is None  # as asked
    chosen = attrs["params"]["reuse"]
    assert chosen in remedy.LADDER and attrs["params"]["jitter"] is True
    fixed = SynthesisParams(**attrs["params"])
    synthesize(store, fixed, name="fixed")
    np.testing.assert_array_equal(
        read_group(store, "synthesis/fixed")[0]["source_map"], arrays["source_map"]
    )


@pytest.mark.parametrize("wrap", [False, True])
def test_near_seams_grows_the_jumps_as_a_maximum_filter(wrap):
    from hdt_pipeline.synthesis.seams import near_seams

    rng = np.random.default_rng(2)
    smap = np.stack(np.indices((23, 19)), axis=-1).astype(np.int32)
    smap[rng.random((23, 19)) < 0.03] += 5  # isolated jumps
    cont, valid = edge_continuity(smap, wrap)
    edge = valid & ~cont
    jump = edge[0] | np.roll(edge[0], 1, axis=1) | edge[1] | np.roll(edge[1], 1, axis=0)
    for radius in (1, 2):
        pad = np.pad(jump, radius, mode="wrap" if wrap else "constant")
        grown = ndimage.maximum_filter(pad, size=2 * radius + 1, mode="constant")
        want = grown[radius:-radius, radius:-radius]
        assert want.any() and not want.all()
        np.testing.assert_array_equal(near_seams(smap, radius, wrap), want)
