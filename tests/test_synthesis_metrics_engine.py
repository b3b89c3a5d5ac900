"""The full metrics over blocks of conditions: the same bytes in process and on a cluster.

The session's 2-process ``LocalCluster`` (``dask_cluster`` in ``conftest.py``).
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest
from test_synthesis import SMALL, blob_texels, make_store

from hdt_pipeline.compute import session
from hdt_pipeline.store import open_store
from hdt_pipeline.synthesis import SynthesisParams, synthesize
from hdt_pipeline.synthesis import metrics as M
from hdt_pipeline.synthesis import metrics_blocks as MB
from hdt_pipeline.synthesis.synthesize import synthesize_map

SIZE, CONDITIONS = 32, 12
#: One condition's float32 vectors: every condition is a block (a task) of its own.
ONE_CONDITION = SIZE * SIZE * 3 * 4


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    texels = blob_texels(SIZE, CONDITIONS)
    return make_store(tmp_path_factory.mktemp("full") / "blobs.hdt", texels)


@pytest.fixture(scope="module")
def smap(store):
    vals = M.texel_vectors(blob_texels(SIZE, CONDITIONS))
    params = SynthesisParams(width=40, height=40, method="quilt", tileable=True, **SMALL)
    return synthesize_map(vals, params)


def group_digests(store: Path, name: str) -> dict[str, str]:
    folder = store / "synthesis" / name
    return {
        str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest()
        for f in sorted(folder.rglob("*"))
        if f.is_file()
    }


def test_block_sums_are_the_whole_computation(store, smap, monkeypatch):
    whole = M.score(open_store(store), smap, True, conditions=CONDITIONS)
    one = MB.score_blocks(store, smap, True, CONDITIONS)
    many = MB.score_blocks(store, smap, True, CONDITIONS, block_bytes=ONE_CONDITION)
    assert len(MB.blocks_of(np.arange(CONDITIONS), SIZE * SIZE, 3, ONE_CONDITION)) == CONDITIONS
    for key in ("seam_error", "structure", "repetition"):
        assert one[key] == pytest.approx(whole[key], rel=1e-12), key
        assert many[key] == pytest.approx(whole[key], rel=1e-12), key
    # 36 dimensions: the exact PCA, as score's
    for key in ("patch_coherence", "coherence_variance_kept"):
        assert many[key] == pytest.approx(whole[key], rel=1e-6), key
    assert many["conditions_scored"] == CONDITIONS and many["sampled"] is False
    monkeypatch.setattr(MB, "EXACT_DIMS", 16)  # 16 columns for 36 dimensions: randomized
    rand = MB.score_blocks(store, smap, True, CONDITIONS, block_bytes=ONE_CONDITION)
    assert rand["patch_coherence"] == pytest.approx(whole["patch_coherence"], rel=0.05)
    assert rand["coherence_variance_kept"] == pytest.approx(whole["coherence_variance_kept"], 0.01)
    assert rand["seam_error"] == many["seam_error"]
    # a map with more jumps (shifted, every 7th row mirrored) has the larger seam error
    shifted = (smap + 5) % SIZE
    shifted[::7] = shifted[::7, ::-1]
    worse = MB.score_blocks(store, shifted, True, CONDITIONS, block_bytes=ONE_CONDITION)
    assert worse["seam_error"] > many["seam_error"]


def test_full_metrics_and_group_are_the_same_bytes_on_the_cluster(
    store, on_cluster, tmp_path, monkeypatch
):
    monkeypatch.setattr(MB, "BLOCK_BYTES", 3 * ONE_CONDITION)  # 4 tasks a pass
    monkeypatch.setattr(MB, "EXACT_DIMS", 16)  # the randomized range finder: 3 passes
    here, there = (shutil.copytree(store, tmp_path / w / store.name) for w in ("here", "there"))
    params = SynthesisParams(width=40, height=40, method="quilt", metrics="full", **SMALL)
    a = synthesize(here, params, "full")
    with session(on_cluster):
        b = synthesize(there, params, "full")
    assert a["metrics"] == b["metrics"]
    assert a["metrics"]["conditions_scored"] == CONDITIONS
    digests = group_digests(here, "full")
    assert "source_map/zarr.json" in digests or len(digests) > 1
    assert digests == group_digests(there, "full")


def test_synthesize_rejects_a_bad_scheduler_and_writes_nothing(store, tmp_path, hdt):
    copy = shutil.copytree(store, tmp_path / store.name)
    out = hdt("synthesize", copy, "--size", "40", "--metrics", "full", "--scheduler", "nowhere")
    assert out.returncode == 2 and "scheduler" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    assert not (copy / "synthesis").exists()
