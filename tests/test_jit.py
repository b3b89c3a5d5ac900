"""``hdt_pipeline.jit.load_cached``: kernels load from numba's cache ahead of their first
call, only what the cache holds, and only while the caller says so."""

from __future__ import annotations

import importlib
import sys

import numpy as np

from hdt_pipeline.jit import load_cached

KERNEL = """
from hdt_pipeline.jit import njit


@njit(cache=True)
def double(x):
    return 2.0 * x
"""


def test_cached_signatures_load_without_a_call_and_uncached_ones_are_left(tmp_path, monkeypatch):
    (tmp_path / "jit_probe.py").write_text(KERNEL)
    monkeypatch.syspath_prepend(str(tmp_path))
    probe = importlib.import_module("jit_probe")
    try:
        assert load_cached([probe.double], lambda: True) == 0  # nothing cached: nothing compiled
        assert not probe.double.overloads
        probe.double(np.ones(3))  # compiled and cached for float64 arrays
        probe = importlib.reload(probe)  # a new dispatcher, as in the next process
        assert not probe.double.overloads
        assert load_cached([probe.double], lambda: False) == 0  # not asked to go on
        assert load_cached([probe.double], lambda: True) == 1
        (sig,) = probe.double.overloads
        assert probe.double._cache_hits[sig] == 1  # loaded, not compiled
        assert load_cached([probe.double], lambda: True) == 0  # loaded already
        assert probe.double(np.ones(3)).tolist() == [2.0, 2.0, 2.0]
    finally:
        sys.modules.pop("jit_probe", None)
