"""One BLAS thread (hdt_pipeline/threads.py): kernel bytes do not follow the BLAS thread count."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

from conftest import thread_env
from threadpoolctl import threadpool_info

from hdt_pipeline.threads import one_blas_thread

#: Hashes of every BLAS-backed kernel whose result reaches an output, on inputs big
#: enough that OpenBLAS splits them over 2 threads (each differed at 1 and 2 threads
#: before the kernels took one).
KERNELS = """
import hashlib
import numpy as np
from hdt_pipeline.analysis import features as analysis
from hdt_pipeline.capture.patterns import band_noise
from hdt_pipeline.synthesis.features import pca_basis

def digest(*arrays):
    return hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes() for a in arrays)).hexdigest()

rng = np.random.default_rng(0)
exact = rng.random((2048, 363), dtype=np.float32) * rng.random(363, dtype=np.float32)
wide = rng.random((1024, 1200), dtype=np.float32) * rng.random(1200, dtype=np.float32)
for name, vectors in (("exact", exact), ("randomized", wide)):
    p = analysis.principal_components(vectors, 16, 0)
    print(name, p.method, digest(p.features, p.components, p.explained_variance))
table = rng.random((1024, 1024))
print("agreement", analysis.distance_agreement(table, rng.random((1024, 16)), 2000, 0))
print("pca_basis", digest(*pca_basis(rng.random((4096, 200)) * rng.random(200), 8)[:2]))
print("band_noise", digest(band_noise(512, np.random.default_rng(1), 2, 60)))
"""


def test_kernels_same_bytes_at_one_and_two_blas_threads():
    outs = []
    for threads in ("1", "2"):
        proc = subprocess.run(
            [sys.executable, "-c", KERNELS],
            capture_output=True,
            text=True,
            env={**os.environ, **thread_env(threads)},
            check=False,
        )
        assert proc.returncode == 0, proc.stderr
        outs.append(proc.stdout)
    assert outs[0].split()[:2] == ["exact", "exact"]
    assert len(outs[0].splitlines()) == 5
    assert outs[0] == outs[1]


def _blas_threads() -> set[int]:
    return {lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"}


def test_a_worker_thread_cannot_lift_the_limit_the_main_thread_holds():
    # OpenBLAS (pthreads) has one pool per process: the worker's limit and its
    # restoring on exit must leave the main thread's limit in force
    seen = []

    def worker():
        with one_blas_thread():
            pass
        seen.append(_blas_threads())

    with one_blas_thread():
        t = threading.Thread(target=worker)
        t.start()
        t.join()
        assert seen == [{1}]
        assert _blas_threads() == {1}


#: A command's limit (cli/main.py): kernels skip threadpoolctl only when OpenBLAS was
#: pinned before it loaded; prints, per case, how often threadpoolctl's limit was
#: entered and the BLAS thread counts the kernel ran with.
COMMAND = """
import sys
from hdt_pipeline import threads
if sys.argv[1] == "pinned":
    threads.one_blas_thread_at_load()
import numpy as np
from threadpoolctl import threadpool_info
if sys.argv[1] == "late":
    threads.one_blas_thread_at_load()
entered = []
limit = threads.threadpool_limits
threads.threadpool_limits = lambda **kw: entered.append(1) or limit(**kw)

@threads.on_one_blas_thread
def kernel():
    return sorted({lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"})

with threads.one_blas_thread_for_command():
    inside = kernel()
outside = kernel()
print(len(entered), inside, outside)
"""


def test_a_command_holding_the_limit_spares_its_kernels_the_scan():
    outs = {}
    for case in ("pinned", "late"):
        proc = subprocess.run(
            [sys.executable, "-c", COMMAND, case],
            capture_output=True,
            text=True,
            env={k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"},
            check=False,
        )
        assert proc.returncode == 0, proc.stderr
        outs[case] = proc.stdout.split(" ", 1)
    # pinned: the command's own limit plus the kernel's call outside it
    assert outs["pinned"] == ["2", "[1] [1]\n"]
    # numpy loaded before the pin: the kernel enters the limit inside the command too
    assert outs["late"][0] == "3"
    assert outs["late"][1].startswith("[1] ")
