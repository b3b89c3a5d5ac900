"""Compile the numba kernels of a run's stages in a second process while the run goes on.

On a cold numba cache (the first run after install) every ``cache=True`` kernel
compiles on its first call, on one core. :func:`ahead` starts a helper process
(``python -m hdt_pipeline.pipeline.warmup``) that compiles, by
``dispatcher.compile(signature)``, the kernels the run's stages will call, last
stage first, while this process runs the stages from the first: when it calls a
kernel the helper has compiled, the kernel loads from the cache. numba writes
each cache file atomically (a temporary file, then ``os.replace``), so a kernel
is either in the cache whole or not at all.

The kernels and signatures of each stage kind are those the demo pipeline
compiles, recorded in ``hdt_pipeline/_data/jit_kernels.json`` by
``python -m hdt_pipeline.pipeline.warmup --record FILE`` (one group per kernel
module, under the first stage kind that calls it). The work is shared out in
*units* (:func:`units`): kernels whose compiling may write the cache of one same
function are one unit, because numba updates a function's cache index by read,
modify, write, and two processes adding different signatures of one function at
the same moment can pair an index entry with the other's code. No unit is
compiled by both processes. The helper asks for each unit before it compiles it
and is refused a unit this process has taken, or one of a stage kind the run has
passed. This process takes a unit when it first looks in the cache for one of
the unit's functions (:class:`_Helper` routes numba's cache loads of those
functions through itself), that is, on its first call of a kernel of the unit;
so it compiles only what its stages call. If the helper is compiling that unit,
it waits for the helper to finish (the kernel then loads from the cache) as long
as the helper keeps at least :data:`MIN_SHARE` of a core; a helper starved by
other work is ended instead, and the kernel compiles here. One exception, which
the cold demo measured faster: when a stage starts while the helper compiles a
unit of its kind, the run first compiles the kind's units the helper has not
had, lowest first, instead of waiting wherever the stage's first calls meet the
helper's units.

A warm cache costs nothing: the index files are read (the stage modules are
imported, as the run does anyway) and no process is started.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import importlib
import json
import os
import subprocess
import sys
import threading
import time
import types
from collections.abc import Callable, Iterator
from importlib import resources
from pathlib import Path
from typing import Any

from .config import STAGE_KINDS

#: the recorded kernels, per stage kind (see module docstring)
MANIFEST = "jit_kernels.json"


#: a manifest file to use instead of the packaged one (one :func:`record` wrote)
MANIFEST_ENV = "HDT_JIT_KERNELS"

#: the least CPU share (of one core) the helper must get while this process waits for it
MIN_SHARE = 0.5
#: seconds between two checks of the helper's CPU time while this process waits for it
WAIT_CHECK_S = 0.5


def load_manifest() -> dict[str, list[dict]]:
    """Stage kind -> ``[{"module", "functions": {name: [signature, ...]}}, ...]``."""
    path = os.environ.get(MANIFEST_ENV)
    if path:
        text = Path(path).read_text()
    else:
        text = (resources.files("hdt_pipeline") / "_data" / MANIFEST).read_text()
    return json.loads(text)["stages"]


def encode_type(t: Any) -> list:
    """A numba argument type as JSON: ``["array", dtype, ndim, layout, readonly]``,
    ``["scalar", dtype]`` or ``["omitted", default]``."""
    from numba.core import types

    if isinstance(t, types.Array):
        return ["array", str(t.dtype), t.ndim, t.layout, not t.mutable]
    if isinstance(t, types.Omitted):
        return ["omitted", t.value]
    if isinstance(t, types.Boolean | types.Integer | types.Float | types.Complex):
        return ["scalar", str(t)]
    raise TypeError(f"no JSON form for the numba type {t!r}")


def decode_type(spec: list) -> Any:
    """The numba type of an :func:`encode_type` form."""
    import numpy as np
    from numba import from_dtype
    from numba.core import types

    kind, *rest = spec
    if kind == "array":
        dtype, ndim, layout, readonly = rest
        return types.Array(from_dtype(np.dtype(dtype)), ndim, layout, readonly=readonly)
    if kind == "omitted":
        return types.Omitted(rest[0])
    return from_dtype(np.dtype(rest[0]))


def kernels(group: dict) -> Iterator[tuple[Any, tuple]]:
    """``(dispatcher, argument types)`` of one manifest group (imports its module)."""
    module = importlib.import_module(group["module"])
    for name, signatures in group["functions"].items():
        dispatcher = getattr(module, name)
        for sig in signatures:
            yield dispatcher, tuple(decode_type(t) for t in sig)


def is_cached(dispatcher: Any, sig: tuple) -> bool:
    """Whether numba's cache holds ``sig`` for ``dispatcher`` (reads its index, loads nothing)."""
    cache = dispatcher._cache
    key = cache._index_key(sig, dispatcher.targetctx.codegen())
    return key in cache._cache_file._load_index()


def _jit_callees(fn: Callable) -> Iterator[Any]:
    """The numba dispatchers ``fn``'s code names: module globals, or attributes of a module
    it names (``K.kernel``); nested functions' code included."""
    from numba.core.dispatcher import Dispatcher

    names: set[str] = set()
    codes = [fn.__code__]
    while codes:
        code = codes.pop()
        names.update(code.co_names)
        codes.extend(c for c in code.co_consts if isinstance(c, types.CodeType))
    for name in names:
        obj = fn.__globals__.get(name)
        module = isinstance(obj, types.ModuleType)
        found = [getattr(obj, n, None) for n in names] if module else [obj]
        yield from (d for d in found if isinstance(d, Dispatcher))


def cache_writes(dispatcher: Any) -> dict[str, Any]:
    """The functions whose numba cache compiling ``dispatcher`` may write, ``module.qualname``
    -> dispatcher: itself and every ``cache=True`` kernel it calls, transitively. A callee
    with ``inline="always"`` is compiled into its caller, not on its own; its callees count."""
    from numba.core.caching import NullCache

    writes: dict[str, Any] = {}
    seen: set[str] = set()
    todo = [dispatcher]
    while todo:
        dispatcher = todo.pop()
        fn = dispatcher.py_func
        name = f"{fn.__module__}.{fn.__qualname__}"
        if name in seen:
            continue
        seen.add(name)
        inlined = dispatcher.targetoptions.get("inline") == "always"
        if not inlined and not isinstance(dispatcher._cache, NullCache):
            writes[name] = dispatcher
        todo.extend(_jit_callees(fn))
    return writes


@dataclasses.dataclass
class Unit:
    """Kernels one process compiles while the other compiles none of them (:func:`units`)."""

    kind: str  #: the stage kind of its first kernel
    groups: list[dict]  #: its kernels, as manifest groups
    writes: dict[str, Any]  #: every function whose cache compiling them may write

    def compile(self) -> None:
        """Compile (or load from the cache) every kernel of the unit."""
        for group in self.groups:
            for dispatcher, sig in kernels(group):
                dispatcher.compile(sig)


def units(kinds: list[str], manifest: dict) -> list[Unit]:
    """The kernels of ``kinds`` (in that order) as units of work for two processes.

    Kernels whose :func:`cache_writes` meet are one unit (transitively), listed at
    its first kernel; every other kernel is a unit of its own.
    """
    items = [
        (kind, group["module"], name, signatures)
        for kind in kinds
        for group in manifest.get(kind, [])
        for name, signatures in group["functions"].items()
    ]
    writes = [cache_writes(getattr(importlib.import_module(m), n)) for _, m, n, _ in items]
    root = list(range(len(items)))

    def find(i: int) -> int:
        while root[i] != i:
            i = root[i]
        return i

    for i in range(len(items)):
        for j in range(i):
            if writes[i].keys() & writes[j].keys():
                root[find(i)] = find(j)
    shares: dict[int, Unit] = {}
    for i, (kind, module, name, signatures) in enumerate(items):
        unit = shares.setdefault(find(i), Unit(kind, [], {}))
        unit.groups.append({"module": module, "functions": {name: signatures}})
        unit.writes.update(writes[i])
    return list(shares.values())


def _cold_kinds(kinds: list[str], manifest: dict) -> list[str]:
    """The kinds among ``kinds`` with a recorded kernel missing from the cache."""
    cold = []
    for kind in kinds:
        for group in manifest.get(kind, []):
            if not all(is_cached(d, sig) for d, sig in kernels(group)):
                cold.append(kind)
                break
    return cold


def _cpu_seconds(pid: int) -> float | None:
    """CPU seconds (user + system) process ``pid`` has used (``/proc``); None if unreadable."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()  # fields from the third (state) on
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class _Helper:
    """This process's side of the helper: grants it units, and makes this process's first
    load of each unit's functions take the unit (or wait for the helper to finish it)."""

    def __init__(self, kinds: list[str]) -> None:
        package_parent = str(Path(__file__).resolve().parents[2])
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [package_parent, env.get("PYTHONPATH")]))
        self._units = units(kinds, load_manifest())
        self._stage = [STAGE_KINDS.index(unit.kind) for unit in self._units]
        self._changed = threading.Condition()
        self._reached = -1  # the highest stage index this process has started
        self._granted: int | None = None  # the unit the helper is compiling
        self._taken: set[int] = set()  # units granted to the helper or taken here
        self._proc = subprocess.Popen(
            [sys.executable, "-m", __name__, *kinds],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env=env,
        )
        # before the first grant (only _answer grants)
        self._guarded: list[Any] = []  # the caches whose loads go through _load
        for index, unit in enumerate(self._units):
            for dispatcher in unit.writes.values():
                cache = dispatcher._cache
                cache.load_overload = functools.partial(self._load, index, cache.load_overload)
                self._guarded.append(cache)
        self._answering = threading.Thread(target=self._answer, daemon=True)
        self._answering.start()

    def _answer(self) -> None:
        # a request for the next unit means the granted one is compiled
        for line in self._proc.stdout:
            unit = int(line)
            with self._changed:
                grant = unit not in self._taken and self._stage[unit] >= self._reached
                self._granted = unit if grant else None
                self._taken.add(unit)
                with contextlib.suppress(OSError):
                    self._proc.stdin.write("yes\n" if grant else "no\n")
                    self._proc.stdin.flush()
                self._changed.notify_all()
        with self._changed:
            self._granted = None
            self._changed.notify_all()

    def _wait_while_progressing(self, unit: int) -> bool:
        """Wait (lock held) until the helper has compiled ``unit``; False if it stops getting
        :data:`MIN_SHARE` of a core first."""
        last_t, last_cpu = time.monotonic(), _cpu_seconds(self._proc.pid)
        while self._granted == unit:
            if last_cpu is None:
                return False
            self._changed.wait(WAIT_CHECK_S)
            t, cpu = time.monotonic(), _cpu_seconds(self._proc.pid)
            if t - last_t < WAIT_CHECK_S or self._granted != unit:
                continue
            if cpu is None or cpu - last_cpu < MIN_SHARE * (t - last_t):
                return False
            last_t, last_cpu = t, cpu
        return True

    def _load(self, unit: int, load: Callable, *args: Any) -> Any:
        """numba's cache load of a function of ``unit`` (it compiles on a miss): the unit is
        this process's from now on; if the helper is compiling it, first wait for it."""
        with self._changed:
            self._taken.add(unit)
            if self._granted == unit:
                self._stop_unless_progressing(unit)
        return load(*args)

    def _stop_unless_progressing(self, unit: int) -> None:
        """(Lock held) wait for the helper to finish ``unit``, or end it if it starves; ended
        under the lock, so that it cannot write that unit's cache files once this process
        compiles them."""
        if not self._wait_while_progressing(unit):
            self._proc.terminate()
            self._proc.wait()

    def _compiling_reached(self) -> bool:
        return self._granted is not None and self._stage[self._granted] == self._reached

    def _take(self) -> int | None:
        """(Lock held) a unit of the reached kind nobody has had, lowest first, taken here;
        or None."""
        for unit, stage in enumerate(self._stage):
            if stage == self._reached and unit not in self._taken:
                self._taken.add(unit)
                return unit
        return None

    def reached(self, kind: str) -> None:
        """This process starts a stage of ``kind``: units of earlier kinds are no longer
        granted (what it still calls of them compiles on the first call). While the helper
        is on a unit of ``kind``, compile here the kind's units it has not had, lowest
        first: the stage needs them all before the helper could reach them (its first call
        of the helper's unit then waits for it, in :meth:`_load`)."""
        with self._changed:
            self._reached = max(self._reached, STAGE_KINDS.index(kind))
            unit = self._take() if self._compiling_reached() else None
        while unit is not None:
            self._units[unit].compile()
            with self._changed:
                unit = self._take() if self._compiling_reached() else None

    def close(self) -> None:
        """End the helper (if it still runs), release its pipes and the caches' loads."""
        if self._proc.poll() is None:
            self._proc.terminate()
        self._proc.wait()
        self._answering.join()
        self._proc.stdin.close()
        self._proc.stdout.close()
        for cache in self._guarded:
            del cache.load_overload


@contextlib.contextmanager
def ahead(kinds: list[str]) -> Iterator[Callable[[str], None]]:
    """Compile the kernels of ``kinds`` in a helper process while the caller runs them.

    ``kinds`` are the kinds of the stages the caller will run, in order; the
    context yields ``reached(kind)``, to call as each stage starts. Nothing is
    started (and numba is not imported) when the cache already holds their kernels.
    """
    cold = _cold_kinds(list(dict.fromkeys(kinds)), load_manifest()) if kinds else []
    if not cold:
        yield lambda kind: None
        return
    helper = _Helper(cold)
    try:
        yield helper.reached
    finally:
        helper.close()


def _compile_ahead(kinds: list[str]) -> None:
    """The helper process: compile the units of ``kinds``, the last first, each once this
    process's owner grants it."""
    # the lowest priority: on an otherwise idle machine the helper still gets the core the
    # run's compiling leaves free, but never parks one of the run's own parallel threads
    # (a parallel region waits at its barrier for its slowest thread)
    with contextlib.suppress(OSError):
        os.nice(19)
    shares = units(kinds, load_manifest())
    for unit in reversed(range(len(shares))):
        print(unit, flush=True)
        if sys.stdin.readline().strip() != "yes":
            return
        shares[unit].compile()


def record(out: Path) -> dict:
    """Run the demo pipeline on an empty numba cache and write the kernels each stage kind compiles.

    Only the kernels called from Python are listed (their callees compile with
    them); each module goes under the first stage kind that calls it.
    """
    import tempfile

    if "numba" in sys.modules:
        raise RuntimeError("record() must run before numba is imported (it empties the cache)")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba")
        from numba.core import event

        from .config import load_pipeline
        from .demo import DEMO_PIPELINE, examples_dir
        from .runner import run_plan
        from .stages import STAGE_ADAPTERS

        current = {"kind": None, "depth": 0}
        modules: dict[str, tuple[str, dict[str, list]]] = {}

        class Listener(event.Listener):
            def on_start(self, ev: event.Event) -> None:
                current["depth"] += 1

            def on_end(self, ev: event.Event) -> None:
                current["depth"] -= 1
                fn = ev.data["dispatcher"].py_func
                if current["depth"] or not fn.__module__.startswith("hdt_pipeline."):
                    return
                functions = modules.setdefault(fn.__module__, (current["kind"], {}))[1]
                sig = [encode_type(t) for t in ev.data["args"]]
                if sig not in functions.setdefault(fn.__name__, []):
                    functions[fn.__name__].append(sig)

        def tracked(kind: str, run: Callable) -> Callable:
            def wrapped(*args: Any) -> Any:
                current["kind"] = kind
                return run(*args)

            return wrapped

        adapters = {
            k: type(a)(a.build, tracked(k, a.run), a.keys) for k, a in STAGE_ADAPTERS.items()
        }
        event.register("numba:compile", Listener())
        plan = load_pipeline(examples_dir() / DEMO_PIPELINE, workdir=Path(tmp) / "demo")
        run_plan(plan, adapters, warm_ahead=False)
    stages: dict[str, list] = {k: [] for k in STAGE_KINDS}
    for module, (kind, functions) in modules.items():
        stages[kind].append({"module": module, "functions": functions})
    doc = {"stages": {k: v for k, v in stages.items() if v}}
    out.write_text(json.dumps(doc, indent=1) + "\n")
    return doc


if __name__ == "__main__":
    if sys.argv[1:2] == ["--record"]:
        record(Path(sys.argv[2]))
    else:
        _compile_ahead(sys.argv[1:])
