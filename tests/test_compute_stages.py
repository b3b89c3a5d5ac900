"""Export's factorization and frame sequences on the engine: the same bytes on a real cluster.

The session's 2-process ``LocalCluster`` (``dask_cluster`` in ``conftest.py``).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from test_render_support import make_store, quad, write_asset

from hdt_pipeline.compute import session
from hdt_pipeline.errors import ParameterError
from hdt_pipeline.export import ExportParams, export
from hdt_pipeline.render import RenderParams
from hdt_pipeline.render.sequence import frame_path, parse_frames, render_sequence

pytest.importorskip("distributed")


def sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    """An analytic BTF on the coarse grid (a full view x light product), 16 px."""
    return make_store(tmp_path_factory.mktemp("st") / "m.hdt", "coarse", 16)


@pytest.mark.parametrize("variant", [{}, {"dynamic_range": "log"}])  # DFMF; FMF1 of log values
def test_export_btf_factorization_on_the_cluster_writes_the_same_file(
    store, on_cluster, tmp_path, variant
):
    # a small memory budget: many blocks, so several tasks per pass
    params = ExportParams(format="btf", components=5, scalar="float", max_components=8, **variant)
    here = export(store, params, tmp_path / "here.btf")
    with session(on_cluster):
        there = export(store, params, tmp_path / "there.btf")
    assert there["rel_error"] == here["rel_error"] and there["components"] == [5, 5, 5]
    assert sha(tmp_path / "there.btf") == sha(tmp_path / "here.btf")


@pytest.mark.slow  # each worker process loads USD and the render kernels: about 70 s loaded
def test_frames_render_one_task_each_and_the_same_bytes_on_the_cluster(store, on_cluster, tmp_path):
    pts, faces, st = quad()
    asset = write_asset(
        store.parent / "a.usda", store, pts, faces, st, eye=(0, 0, 3), target=(0, 0, 0)
    )
    params = RenderParams(width=24, height=16, interp="nearest")
    frames = parse_frames("1:3")
    here = render_sequence(asset, params, frames, tmp_path / "here" / "f.exr")
    with session(on_cluster):
        there = render_sequence(asset, params, frames, tmp_path / "there" / "f.exr")
    assert there["outputs"] == [str(frame_path(tmp_path / "there" / "f.exr", f)) for f in frames]
    assert there["scheduler"] == on_cluster.scheduler and here["scheduler"] == "inprocess"
    for a, b in zip(here["outputs"], there["outputs"], strict=True):
        assert sha(a) == sha(b)
    assert min(there["pixels_covered"]) > 0


def test_frame_specs_parse_and_bad_ones_name_the_field():
    assert parse_frames("1:3") == [1, 2, 3]
    assert parse_frames("0:10:5") == [0, 5, 10]
    assert frame_path(Path("out/shot.exr"), 7) == Path("out/shot.0007.exr")
    for bad in ("3", "3:1", "1:5:0", "a:b", "1:2:3:4"):
        with pytest.raises(ParameterError) as err:
            parse_frames(bad)
        assert err.value.field == "frames"
