"""Compiling later stages' kernels ahead in a helper process (hdt_pipeline/pipeline/warmup.py)."""

from __future__ import annotations

import contextlib
import importlib
import inspect
import json
import os
import signal
import sys
import textwrap
import threading
import time

import numpy as np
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


def _install(tmp_path, monkeypatch, sources: dict[str, str], stages: dict[str, list]) -> None:
    """Modules ``sources`` (name -> source) on the path, an empty numba cache, and a manifest
    of ``stages`` (kind -> groups)."""
    for name, source in sources.items():
        (tmp_path / f"{name}.py").write_text(source)
    manifest = tmp_path / "kernels.json"
    manifest.write_text(json.dumps({"stages": stages}))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv(warmup.MANIFEST_ENV, str(manifest))
    monkeypatch.syspath_prepend(str(tmp_path))
    from numba.core import config

    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "cache"))
    for name in sources:
        importlib.import_module(name)


def _module_name(tmp_path, stem: str) -> str:
    return f"warmup_{stem}_{tmp_path.name.replace('-', '_')}"


@pytest.fixture
def probe(tmp_path, monkeypatch):
    """A one-kernel module on the path, an empty numba cache, and a manifest listing the kernel
    under ``analyze``; returns (dispatcher, signature)."""
    name = _module_name(tmp_path, "probe")
    groups = [{"module": name, "functions": {"scaled_sum": PROBE_SIG}}]
    _install(tmp_path, monkeypatch, {name: PROBE}, {"analyze": groups})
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


def test_a_passed_kind_is_not_compiled_by_the_helper(probe):
    dispatcher, sig = probe
    with warmup.ahead(["analyze", "synthesize"]) as reached:
        reached("analyze")
        reached("synthesize")  # before the helper asks: it is refused and exits by itself
        assert reached.__self__._proc.wait(timeout=60) == 0
    assert not warmup.is_cached(dispatcher, sig)


def _granted(helper, seconds=60.0) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if helper._granted is not None:
            return True
        time.sleep(0.001)
    return False


@contextlib.contextmanager
def _stopped(pid: int):
    """The process ``pid`` held (SIGSTOP) for the block, then let go."""
    os.kill(pid, signal.SIGSTOP)
    try:
        yield
    finally:
        os.kill(pid, signal.SIGCONT)


def _call_in_thread(kernel) -> threading.Thread:
    call = threading.Thread(target=kernel, args=(np.ones(3), 2), daemon=True)
    call.start()
    return call


def test_calling_a_kernel_the_helper_compiles_waits_and_loads_it(probe, monkeypatch):
    dispatcher, _ = probe
    monkeypatch.setattr(warmup, "MIN_SHARE", 0.0)  # waited for, even while stopped
    with warmup.ahead(["analyze"]) as reached:  # a single stage gets a helper too
        reached("analyze")
        helper = reached.__self__
        assert _granted(helper)
        with _stopped(helper._proc.pid):
            call = _call_in_thread(dispatcher)
            call.join(1.0)
            assert call.is_alive(), "the call did not wait for the helper's unit"
        call.join(60)
        assert not call.is_alive()
        assert helper._proc.wait(timeout=60) == 0
    assert sum(dispatcher._cache_hits.values()) == 1  # loaded what the helper compiled
    assert sum(dispatcher._cache_misses.values()) == 0


def test_a_starved_helper_is_ended_not_waited_for(probe, monkeypatch):
    dispatcher, _ = probe
    monkeypatch.setattr(warmup, "WAIT_CHECK_S", 0.01)
    monkeypatch.setattr(warmup, "_cpu_seconds", lambda pid: 1.0)  # no CPU progress
    with warmup.ahead(["analyze"]) as reached:
        reached("analyze")
        helper = reached.__self__
        assert _granted(helper)
        assert dispatcher(np.ones(3), 2) == 6.0
        assert helper._proc.returncode == -signal.SIGTERM
    assert sum(dispatcher._cache_misses.values()) == 1  # compiled here


CALLS = textwrap.dedent(
    """
    from numba import njit


    @njit(cache=True)
    def shared(x):
        return x + 1


    @njit(cache=True, inline="always")
    def inlined(x):
        return x * 2


    @njit(cache=True)
    def a(x):
        return shared(x)


    @njit(cache=True)
    def b(x):
        return shared(x) - 1


    @njit(cache=True)
    def c(x):
        return inlined(x)


    @njit(cache=True)
    def d(x):
        return inlined(x) - 1
    """
)
INT_SIG = [[["scalar", "int64"]]]


def test_kernels_writing_one_function_cache_are_one_unit(tmp_path, monkeypatch):
    calls = _module_name(tmp_path, "calls")
    later = _module_name(tmp_path, "later")
    # a later stage's kernel reaching ``shared`` through the module (``C.shared``)
    later_src = f"from numba import njit\nimport {calls} as C\n\n\n"
    later_src += "@njit(cache=True)\ndef e(x):\n    return C.shared(x) * 3\n"
    sigs = dict.fromkeys("abcd", INT_SIG)
    stages = {
        "analyze": [{"module": calls, "functions": sigs}],
        "synthesize": [{"module": later, "functions": {"e": INT_SIG}}],
    }
    _install(tmp_path, monkeypatch, {calls: CALLS, later: later_src}, stages)
    try:
        c_writes = warmup.cache_writes(sys.modules[calls].c)
        assert c_writes.keys() == {f"{calls}.c"}  # inlined: not its own
        e_writes = warmup.cache_writes(sys.modules[later].e)
        assert e_writes == {
            f"{later}.e": sys.modules[later].e,
            f"{calls}.shared": sys.modules[calls].shared,
        }
        shares = warmup.units(["analyze", "synthesize"], warmup.load_manifest())
        named = [(u.kind, [next(iter(g["functions"])) for g in u.groups]) for u in shares]
        # a, b and e share ``shared``; the unit stands at its first kernel's kind
        assert named == [("analyze", ["a", "b", "e"]), ("analyze", ["c"]), ("analyze", ["d"])]
    finally:
        sys.modules.pop(calls, None)
        sys.modules.pop(later, None)


@pytest.fixture
def pair(tmp_path, monkeypatch):
    """Two one-kernel units (``scaled_sum``, ``scaled_sum_too``) of one module under
    ``analyze``, on an empty cache; yields the module."""
    name = _module_name(tmp_path, "pair")
    source = PROBE + PROBE.split("\n\n\n", 1)[1].replace("scaled_sum", "scaled_sum_too")
    functions = {"scaled_sum": PROBE_SIG, "scaled_sum_too": PROBE_SIG}
    stages = {"analyze": [{"module": name, "functions": functions}]}
    _install(tmp_path, monkeypatch, {name: source}, stages)
    yield sys.modules[name]
    sys.modules.pop(name, None)


def test_the_run_compiles_what_it_calls_beside_the_helper(pair):
    """The helper compiles the last unit; a call of the other's kernel meanwhile compiles it
    here without waiting, and the helper is then refused it."""
    module = pair
    group = {"module": module.__name__, "functions": {"scaled_sum": PROBE_SIG}}
    sig = next(warmup.kernels(group))[1]
    with warmup.ahead(["analyze"]) as reached:
        reached("analyze")
        helper = reached.__self__
        assert _granted(helper) and helper._granted == 1  # the last unit first
        with _stopped(helper._proc.pid):
            call = _call_in_thread(module.scaled_sum)
            call.join(60)
            assert not call.is_alive(), "the call waited for the helper's other unit"
            assert helper._taken == {0, 1}  # its unit is this process's now
        assert sum(module.scaled_sum._cache_misses.values()) == 1  # compiled here
        assert helper._proc.wait(timeout=60) == 0  # refused the taken unit, it exited
        assert warmup.is_cached(module.scaled_sum_too, sig)
    assert module.scaled_sum_too.signatures == []  # the helper compiled it


def test_a_stage_starting_while_the_helper_is_on_its_kind_compiles_the_rest(pair):
    """Reaching the kind the helper is on compiles the kind's other units here, calls or not,
    without waiting for the helper's."""
    module = pair
    with warmup.ahead(["capture", "analyze"]) as reached:
        reached("capture")
        helper = reached.__self__
        assert _granted(helper) and helper._granted == 1
        with _stopped(helper._proc.pid):
            reached("analyze")  # returns with the helper held
            assert module.scaled_sum.signatures  # compiled here, never called
            assert module.scaled_sum_too.signatures == []
        assert helper._proc.wait(timeout=60) == 0


@pytest.mark.parametrize(
    ("command", "kind"),
    [("synthesize", "synthesize"), ("capture", "capture"), ("render", "map"), ("ingest", None)],
)
def test_a_stage_command_compiles_its_kernels_beside_a_helper(monkeypatch, command, kind):
    from hdt_pipeline.cli import main as cli_main

    calls = []

    @contextlib.contextmanager
    def ahead(kinds):
        calls.append(("ahead", kinds))
        yield lambda kind: calls.append(("reached", kind))

    monkeypatch.setattr(warmup, "ahead", ahead)
    with cli_main._kernels_ahead(command):
        calls.append(("run", command))
    expected = [("ahead", [kind]), ("reached", kind)] if kind else []
    assert calls == [*expected, ("run", command)]
