"""The compute engine: the same bytes in process and on a real Dask cluster, and faults.

The session's ``dask.distributed.LocalCluster`` of 2 worker processes
(``dask_cluster`` in ``conftest.py``) serves the module; a worker plugin kills
its worker process as a task of ours starts executing.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import pytest

from hdt_pipeline.analysis import AnalysisParams, analyze
from hdt_pipeline.compute import ComputeParams, current, parse_scheduler, session
from hdt_pipeline.errors import ImageError, ParameterError
from hdt_pipeline.ingest import IngestParams, ingest

distributed = pytest.importorskip("distributed")


def file_digests(folder: Path) -> dict[str, str]:
    """sha256 of every file under ``folder``, by relative path."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def btf(tmp_path_factory) -> Path:
    from benchmarks.formats import write_synthetic_btf

    path = tmp_path_factory.mktemp("btf") / "synthetic.btf"
    write_synthetic_btf(path, "coarse", 48, 4)
    return path


@pytest.fixture(scope="module")
def reference(btf, tmp_path_factory) -> Path:
    """The in-process ingest and analysis of ``btf`` (the bytes every engine must write)."""
    out = tmp_path_factory.mktemp("ref") / "store.hdt"
    ingest(btf, out, IngestParams(threads=2))
    analyze(out, AnalysisParams(keep=12, method="greedy"))
    return out


class KillOnce(distributed.WorkerPlugin):
    """Kill the worker process as one of our tasks starts: once per marker file, or
    (``every=True``) every time, touching the marker."""

    name = "hdt-kill"

    def __init__(self, marker: str, every: bool = False) -> None:
        self.marker = marker
        self.every = every

    def transition(self, key, start, finish, **kwargs):
        name = key[0] if isinstance(key, tuple) else str(key)
        if finish == "executing" and name.startswith("_call-"):
            if self.every or not os.path.exists(self.marker):
                Path(self.marker).touch()
                os._exit(1)


def test_scheduler_specs_parse_and_bad_ones_name_the_field():
    assert parse_scheduler("inprocess") == ("inprocess", None)
    assert parse_scheduler("processes:3") == ("processes", 3)
    assert parse_scheduler("threads") == ("threads", None)
    assert parse_scheduler("tcp://10.0.0.1:8786") == ("address", "tcp://10.0.0.1:8786")
    for bad in ("dask", "processes:0", "inprocess:2", "threads:x"):
        with pytest.raises(ParameterError) as err:
            ComputeParams(scheduler=bad)
        assert err.value.field == "scheduler"


def test_inprocess_session_is_the_default_engine():
    with session(ComputeParams()) as engine:
        assert engine is None and current().local


def test_input_errors_survive_pickling():
    import pickle

    err = pickle.loads(pickle.dumps(ImageError("a.exr", "bad pixels", field="pixels")))
    assert (type(err), err.file, err.field, str(err)) == (
        ImageError,
        "a.exr",
        "pixels",
        "a.exr: pixels: bad pixels",
    )


def test_cluster_writes_the_same_store_and_analysis(btf, reference, on_cluster, tmp_path):
    out = tmp_path / "store.hdt"
    with session(on_cluster) as engine:
        assert not engine.local and engine.workers == 2
        summary = ingest(btf, out, IngestParams(threads=2))
        assert summary["scheduler"] == on_cluster.scheduler
        analyze(out, AnalysisParams(keep=12, method="greedy"))
    assert file_digests(out) == file_digests(reference)


def test_a_task_that_raises_stops_the_stage_and_leaves_no_store(on_cluster, tmp_path, rng):
    from tests.test_ingest_support import nothing_written, random_images, write_capture

    pixels = random_images(rng, 5)
    pixels[3][2, 5, 1] = np.nan  # found by the task that decodes it, on a worker
    src = write_capture(tmp_path / "cap", pixels, dtype="float")
    out = tmp_path / "store.hdt"
    with session(on_cluster), pytest.raises(ImageError) as err:
        ingest(src, out, IngestParams())
    assert "tl030_pl240_tv030_pv060.exr" in err.value.file and "NaN" in str(err.value)
    assert nothing_written(out)


def test_local_threads_engine_writes_the_same_analysis(reference, tmp_path):
    import shutil

    out = tmp_path / "a" / "store.hdt"
    shutil.copytree(reference, out)
    shutil.rmtree(out / "analysis")
    with session(ComputeParams(scheduler="threads:2")):
        analyze(out, AnalysisParams(keep=12, method="adaptive"))
    want = tmp_path / "b" / "store.hdt"
    shutil.copytree(reference, want)
    shutil.rmtree(want / "analysis")
    analyze(want, AnalysisParams(keep=12, method="adaptive"))
    assert file_digests(out) == file_digests(want)


def test_pipeline_file_compute_table_is_checked(tmp_path):
    from hdt_pipeline.errors import InputError
    from hdt_pipeline.pipeline.config import plan_pipeline

    doc = {
        "schema": "hdt.pipeline/1",
        "materials": {"m": {"source": "cap.btf"}},
        "scene": {"mesh": "plane.obj", "material": "m"},
    }
    for name in ("cap.btf", "plane.obj"):
        (tmp_path / name).touch()
    pipe = tmp_path / "p.toml"
    assert plan_pipeline(doc, pipe).compute == ComputeParams()
    doc["compute"] = {"scheduler": "processes:2"}
    assert plan_pipeline(doc, pipe).compute.scheduler == "processes:2"
    doc["compute"] = {"scheduler": "yarn"}
    with pytest.raises(InputError) as err:
        plan_pipeline(doc, pipe)
    assert (err.value.file, err.value.field) == (str(pipe), "compute.scheduler")


@pytest.mark.slow
def test_a_worker_killed_mid_ingest_is_retried_and_the_store_is_whole(
    btf, reference, on_cluster, tmp_path
):
    marker = tmp_path / "killed"
    out = tmp_path / "store.hdt"
    with session(on_cluster) as engine:
        engine.client.register_plugin(KillOnce(str(marker)))
        try:
            ingest(btf, out, IngestParams(threads=2))
            analyze(out, AnalysisParams(keep=12, method="greedy"))
        finally:
            engine.client.unregister_worker_plugin(KillOnce.name)
    assert marker.exists()  # a worker did die
    assert file_digests(out) == file_digests(reference)


@pytest.mark.slow
def test_a_task_that_keeps_killing_workers_exits_2_in_one_line_and_leaves_no_store(
    btf, own_cluster, tmp_path, hdt
):
    from tests.test_ingest_support import nothing_written

    marker = tmp_path / "killed"
    out = tmp_path / "store.hdt"
    with distributed.Client(own_cluster.scheduler) as client:
        client.wait_for_workers(2, timeout=60)
        client.register_plugin(KillOnce(str(marker), every=True))
        # a timeout: a run that hangs fails the test instead of the suite
        done = hdt("ingest", btf, "--out", out, "--scheduler", own_cluster.scheduler, timeout=240)
    assert marker.exists()
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"error: {own_cluster.scheduler}: a task ran on 2"
    )
    assert nothing_written(out)
