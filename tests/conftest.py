"""Shared fixtures: the real test data beside the clone, seeded RNGs, the CLI runner."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
#: ``../shared/data`` beside the clone (the same copy exists beside CI's clone).
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The real test data folder; a missing copy is an error, never a skip."""
    if not SHARED_DATA.is_dir():
        raise FileNotFoundError(f"shared test data not found beside the clone: {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def run_hdt(
    *args: str, env: dict | None = None, cwd: Path | None = None
) -> subprocess.CompletedProcess:
    """Run the ``hdt`` CLI in a subprocess: returns the completed process (text output)."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", "hdt_pipeline.cli.main", *map(str, args)],
        capture_output=True,
        text=True,
        env=full_env,
        cwd=cwd,
        check=False,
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
