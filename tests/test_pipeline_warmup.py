"""Compiling later stages' kernels ahead in a helper process (hdt_pipeline/pipeline/warmup.py)."""

from __future__ import annotations

import importlib
import inspect
import json
import signal
import sys
import textwrap
import time

import pytest
from numba.core import types
from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher

from hdt_pipeline.pipeline import warmup
from hdt_pipeline.pipeline.config import STAGE_KINDS

PROBE = textwrap.dedent(
    """
    import numpy as np
    from numba import njit


    @njit(cache=True)
    def scaled_sum(x, k):
        acc = 0.0
        for i in range(x.shape[0]):
            acc += x[i] * k
        return acc
    """
)
PROBE_SIG = [[["array", "float64", 1, "C", False], ["scalar", "int64"]]]


@pytest.fixture
def probe(tmp_path, monkeypatch):
    """A one-kernel module on the path, an empty numba cache, and a manifest listing the kernel
    under ``analyze``; returns (dispatcher, signature)."""
    name = f"warmup_probe_{tmp_path.name.replace('-', '_')}"
    (tmp_path / f"{name}.py").write_text(PROBE)
    manifest = tmp_path / "kernels.json"
    groups = [{"module": name, "functions": {"scaled_sum": PROBE_SIG}}]
    manifest.write_text(json.dumps({"stages": {"analyze": groups}}))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv(warmup.MANIFEST_ENV, str(manifest))
    monkeypatch.syspath_prepend(str(tmp_path))
    from numba.core import config

    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "cache"))
    importlib.import_module(name)
    yield next(warmup.kernels(groups[0]))
    sys.modules.pop(name, None)


def _wait_cached(dispatcher, sig, seconds=60.0) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if warmup.is_cached(dispatcher, sig):
            return True
        time.sleep(0.1)
    return False


def test_types_round_trip():
    for t in [
        types.Array(types.float32, 3, "C"),
        types.Array(types.int32, 2, "F", readonly=True),
        types.boolean,
        types.int64,
        types.complex64,
        types.Omitted(None),
        types.Omitted(0.0),
    ]:
        assert warmup.decode_type(json.loads(json.dumps(warmup.encode_type(t)))) == t
    with pytest.raises(TypeError, match="no JSON form"):
        warmup.encode_type(types.UniTuple(types.int64, 2))


def test_packaged_manifest_names_cached_kernels_of_known_stages():
    manifest = warmup.load_manifest()
    assert set(manifest) <= set(STAGE_KINDS)
    assert {"analyze", "synthesize", "map"} <= set(manifest)
    for groups in manifest.values():
        for group in groups:
            module = importlib.import_module(group["module"])
            for name, sigs in group["functions"].items():
                fn = getattr(module, name)
                assert isinstance(fn, CPUDispatcher) and not isinstance(fn._cache, NullCache), name
                arity = len(inspect.signature(fn.py_func).parameters)
                assert sigs and all(len(s) == arity for s in sigs), name


def test_cold_cache_compiles_the_later_stage_in_the_helper(probe):
    dispatcher, sig = probe
    assert not warmup.is_cached(dispatcher, sig)
    with warmup.ahead(["capture", "analyze"]) as reached:
        reached("capture")
        assert _wait_cached(dispatcher, sig), "the helper did not compile the analyze kernel"
        reached("analyze")
    assert dispatcher.signatures == []  # this process compiled nothing


def test_warm_cache_starts_no_process(probe, monkeypatch):
    dispatcher, sig = probe
    dispatcher.compile(sig)  # now in the cache
    monkeypatch.setattr(warmup.subprocess, "Popen", pytest.fail)
    with warmup.ahead(["capture", "analyze"]) as reached:
        reached("capture")
        reached("analyze")


def test_reached_stage_is_not_compiled_by_the_helper(probe):
    dispatcher, sig = probe
    with warmup.ahead(["capture", "analyze"]) as reached:
        reached("capture")
        reached("analyze")  # before the helper asks: it is refused and exits by itself
        assert reached.__self__._proc.wait(timeout=60) == 0
    assert not warmup.is_cached(dispatcher, sig)


def _granted(helper, seconds=60.0) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if helper._granted is not None:
            return True
        time.sleep(0.001)
    return False


def test_reaching_the_kind_the_helper_compiles_waits_for_it(probe, monkeypatch):
    dispatcher, sig = probe
    monkeypatch.setattr(warmup, "MIN_SHARE", 0.0)  # waited for however busy the machine is
    with warmup.ahead(["capture", "analyze"]) as reached:
        reached("capture")
        assert _granted(reached.__self__)
        reached("analyze")  # returns once the helper has compiled the kind
        assert warmup.is_cached(dispatcher, sig)
        assert reached.__self__._proc.wait(timeout=60) == 0  # it finished, it was not ended
    assert dispatcher.signatures == []


def test_a_starved_helper_is_ended_not_waited_for(probe, monkeypatch):
    dispatcher, sig = probe
    monkeypatch.setattr(warmup, "WAIT_CHECK_S", 0.01)
    monkeypatch.setattr(warmup, "_cpu_seconds", lambda pid: 1.0)  # no CPU progress
    with warmup.ahead(["capture", "analyze"]) as reached:
        reached("capture")
        assert _granted(reached.__self__)
        reached("analyze")
        assert reached.__self__._proc.returncode == -signal.SIGTERM
    assert not warmup.is_cached(dispatcher, sig)
