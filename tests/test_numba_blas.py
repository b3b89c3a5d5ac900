"""numba's BLAS check without the scipy.linalg package (hdt_pipeline/numba_blas.py).

Each check runs in a fresh interpreter: whether ``scipy.linalg`` is imported
depends on what the process loaded before.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: a stage's kernel loaded (or compiled) and called, then what numba and scipy hold
FIRST_KERNEL = """
import json, sys
import numpy as np
from hdt_pipeline.ingest import _kernels
found = _kernels.any_nonfinite(np.array([0x7C00], np.uint16))
from numba.np import arraymath
state = {
    "found": bool(found),
    "have_blas": arraymath._HAVE_BLAS,
    "linalg_package": "scipy.linalg" in sys.modules,
    "preloaded": "scipy.linalg.cython_blas" in sys.modules,
}
"""
#: then a kernel calling BLAS, and the package imported after
LATER_BLAS = """
from numba import njit
import scipy.linalg
from scipy.linalg import cython_blas

@njit(cache=False)
def product(a, b):
    return np.dot(a, b)

state["dot"] = product(np.eye(3) * 2.0, np.arange(3.0)).tolist()
state["same_module"] = cython_blas is sys.modules["scipy.linalg.cython_blas"]
state["solve"] = scipy.linalg.solve(np.eye(2) * 4.0, np.ones(2)).tolist()
"""


def _run(code: str, tmp_path: Path) -> dict:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])),
        "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
    }
    proc = subprocess.run(
        [sys.executable, "-c", code + "\nprint(json.dumps(state))"],
        capture_output=True,
        text=True,
        env=env,
        cwd=REPO,
        check=True,
    )
    return json.loads(proc.stdout.splitlines()[-1])


def test_first_kernel_does_not_import_the_linalg_package(tmp_path):
    state = _run(FIRST_KERNEL, tmp_path)
    assert state == {
        "found": True,
        "have_blas": True,
        "linalg_package": False,
        "preloaded": True,
    }


def test_blas_kernels_and_the_package_work_after_the_preload(tmp_path):
    state = _run(FIRST_KERNEL + LATER_BLAS, tmp_path)
    assert state["dot"] == [0.0, 2.0, 4.0]
    assert state["same_module"] is True
    assert state["solve"] == [0.25, 0.25]
