"""One compiled module of SciPy loaded from its file, none of its packages imported (#16).

Importing a SciPy subpackage runs its ``__init__``: the array-API layer, docstring
parsing, often ``scipy.special``; tenths of a second for a command that needs one
extension module of it, which imports nothing of SciPy itself. :func:`load_alone`
loads such a module from SciPy's folder under its own dotted name. Callers:
:mod:`hdt_pipeline.numba_blas` (numba's BLAS check) and
:mod:`hdt_pipeline.synthesis._fft` (pocketfft). A later ordinary import of the same
name finds the module in ``sys.modules``.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
from pathlib import Path
from types import ModuleType


def load_alone(name: str) -> ModuleType | None:
    """SciPy's extension module ``name`` (``"scipy.linalg.cython_blas"``), loaded from its
    file and registered in ``sys.modules``; None where no such file is found or it does not
    load (the caller then imports it the ordinary way)."""
    scipy = importlib.util.find_spec("scipy")  # finds the package without importing it
    if scipy is None or not scipy.submodule_search_locations:
        return None
    *folders, stem = name.split(".")[1:]
    for root in scipy.submodule_search_locations:
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            path = Path(root, *folders, stem + suffix)
            if path.is_file():
                spec = importlib.util.spec_from_file_location(name, path)
                module = importlib.util.module_from_spec(spec)
                sys.modules[name] = module
                try:
                    spec.loader.exec_module(module)
                except Exception:
                    del sys.modules[name]
                    return None
                return module
    return None
