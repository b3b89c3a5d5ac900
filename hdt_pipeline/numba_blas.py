"""numba's BLAS check without importing the whole of ``scipy.linalg`` (#16).

The first kernel a process loads from numba's cache (or compiles) makes numba
refresh its CPU target, which imports ``numba.np.arraymath``; that module checks
at import that BLAS is there by importing ``scipy.linalg.cython_blas``. Whatever
the kernel does (no numpy function in it decides this), Python first imports the
package ``scipy.linalg``, all of it, and through scipy's array-API layer
``numpy.f2py`` and ``numpy.testing``: 0.15-0.25 s of every command whose stage
calls a kernel, for a module numba only asks for.

The extension module needs nothing of its package: :func:`preload` loads it alone,
under its own name, before the first kernel loads. numba's check then finds it (and
numba's BLAS calls look their functions up in the same module), the kernels are
the same machine code, and ``scipy.linalg`` is imported only where it is used. A
later ``import scipy.linalg`` imports the package as usual, and ``from scipy.linalg
import cython_blas`` gives this module (the package's attribute of that name is not
set: nothing here reads it). :mod:`hdt_pipeline.jit`, where every kernel module takes
numba's decorators from, calls it when imported.
"""

from __future__ import annotations

import sys

from .scipy_alone import load_alone

MODULE = "scipy.linalg.cython_blas"


def preload() -> None:
    """Load ``scipy.linalg.cython_blas`` without its package (it imports numpy and the
    top of ``scipy``), unless numba's check ran already or the package is imported;
    where the module is not found or does not load, numba imports it as it would have."""
    if any(m in sys.modules for m in (MODULE, "scipy.linalg", "numba.np.arraymath")):
        return
    load_alone(MODULE)
