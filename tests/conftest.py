"""Shared fixtures: the real test data in ``tests/data``, seeded RNGs, the CLI runner."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
#: Real test data copied into the repo, with its sources and licences (``tests/data/README.md``).
TEST_DATA = REPO / "tests" / "data"


@pytest.fixture(scope="session")
def test_data() -> Path:
    """The real test data folder (meshes, the UBO2014 sampling) inside the repo."""
    return TEST_DATA


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def thread_env(threads: int | str) -> dict[str, str]:
    """Environment variables that give a subprocess ``threads`` numba and BLAS threads.

    The determinism tests run a command at 1 and at 2 threads of both: numba's
    parallel kernels and OpenBLAS (or an OpenMP BLAS) split their work by them.
    """
    n = str(threads)
    return {"NUMBA_NUM_THREADS": n, "OPENBLAS_NUM_THREADS": n, "OMP_NUM_THREADS": n}


def run_hdt(
    *args: str, env: dict | None = None, cwd: Path | None = None, timeout: float | None = None
) -> subprocess.CompletedProcess:
    """Run the ``hdt`` CLI in a subprocess: returns the completed process (text output).

    ``timeout`` (s): past it the process is killed and the test fails.
    """
    full_env = dict(os.environ)
    full_env.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", "hdt_pipeline.cli.main", *map(str, args)],
        capture_output=True,
        text=True,
        env=full_env,
        cwd=cwd,
        check=False,
        timeout=timeout,
    )


@pytest.fixture
def hdt():
    """The CLI runner: ``hdt("ingest", path, "--out", out)`` -> CompletedProcess."""
    return run_hdt


def pytest_addoption(parser):
    """``--regen-golden``: rewrite the golden reference images (tests/golden/) on purpose."""
    parser.addoption(
        "--regen-golden",
        action="store_true",
        default=False,
        help="rewrite the golden reference images in tests/golden/ instead of comparing",
    )


@contextlib.contextmanager
def _local_cluster():
    """A real ``dask.distributed.LocalCluster`` of 2 worker processes, one retry for a task
    whose worker died (the default is 3), so the fault tests stay quick."""
    distributed = pytest.importorskip("distributed")
    import dask

    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        with distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as lc:
            yield lc


@pytest.fixture(scope="session")
def dask_cluster():
    """One :func:`_local_cluster` for the whole run, started by the first test that asks
    for it (its start-up is paid once)."""
    with _local_cluster() as lc:
        yield lc


@pytest.fixture
def own_cluster():
    """``ComputeParams`` of a :func:`_local_cluster` of the test's own, for a test that
    leaves its workers dead (the shared one's nannies may not bring them back)."""
    from hdt_pipeline.compute import ComputeParams

    with _local_cluster() as lc:
        yield ComputeParams(scheduler=lc.scheduler_address)


@pytest.fixture
def on_cluster(dask_cluster):
    """``ComputeParams`` naming the shared cluster's scheduler, once both workers are up."""
    import distributed

    from hdt_pipeline.compute import ComputeParams

    with distributed.Client(dask_cluster.scheduler_address) as client:
        client.wait_for_workers(2, timeout=60)
    return ComputeParams(scheduler=dask_cluster.scheduler_address)
