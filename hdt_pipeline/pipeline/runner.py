"""``hdt run``: execute a plan, skipping stages whose inputs and parameters did not change.

Each stage gets a *stamp*: the hash of its kind, parameters, the toolkit
version, the stamps of the stages it depends on, and a fingerprint of its
external input files: small files (a manifest, a mesh) hashed whole, folders
and the images a capture manifest lists by their sizes and mtimes. The stamps
of the last successful run live in ``WORKDIR/.hdt-run.json`` (written
atomically after each stage). A stage is skipped when its stamp is unchanged
and its outputs exist; changing one parameter changes that stage's stamp and
so every stamp downstream of it.
Planning and stamping import no stage module and no numpy (only the ingest's
manifest parser, to list a manifest's images); the state also records the
digest of the pipeline document it ran (``config.VALIDATED_KEY``), so the same
document is not checked against the schema again and a run with nothing to do
imports no jsonschema either.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from .. import __version__, atomic
from ..errors import InputError
from ..hashing import canonical_json, hash_file, hash_json
from ..progress import ProgressFn
from . import warmup
from .config import STAGE_KINDS, STATE_FILE, VALIDATED_KEY, Plan, Stage


def fingerprint(path: Path) -> dict:
    """Cheap content fingerprint of an input file or folder: names, sizes, mtimes.

    A capture folder of thousands of images is fingerprinted without reading
    the images; a small file (a manifest, a mesh) is hashed whole.
    """
    if path.is_dir():
        files = sorted(p for p in path.rglob("*") if p.is_file())
        return {str(p.relative_to(path)): [p.stat().st_size, p.stat().st_mtime_ns] for p in files}
    if path.stat().st_size <= 64 << 20:
        return {"sha256": hash_file(path)}
    st = path.stat()
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def stat_fingerprint(path: str | Path) -> list[int] | None:
    """``[size, mtime_ns]`` of a file, or None when it is missing (the stage reruns, and fails)."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return [st.st_size, st.st_mtime_ns]


def stamps(plan: Plan) -> dict[str, str]:
    """The stamp of every stage of the plan (see module docstring)."""
    out: dict[str, str] = {}
    for s in plan.stages:
        doc = {
            "kind": s.kind,
            "params": s.params,
            "version": __version__,
            "deps": [out[d] for d in s.deps],
            "inputs": {str(p): fingerprint(p) for p in s.inputs},
        }
        if s.watched:
            doc["watched"] = {p: stat_fingerprint(p) for p in s.watched}
        out[s.key] = hash_json(doc)
    return out


def _read_state(workdir: Path) -> dict:
    try:
        return json.loads((workdir / STATE_FILE).read_text())
    except (OSError, ValueError):
        return {}


def stale_stages(
    plan: Plan, state: dict, stamp: dict[str, str], force: str | None = None
) -> list[str]:
    """Keys of the stages a run would execute, in order (see module docstring).

    Parameters
    ----------
    state : the last run's state (``WORKDIR/.hdt-run.json``)
    stamp : :func:`stamps` of the plan
    """
    if force is not None and force not in STAGE_KINDS:
        raise InputError("--force", f"expected one of {', '.join(STAGE_KINDS)}, got {force!r}")
    forced = set(STAGE_KINDS[STAGE_KINDS.index(force) :]) if force else set()
    stale: list[str] = []
    for s in plan.stages:
        if not (
            state.get(s.key, {}).get("stamp") == stamp[s.key]
            and all(p.exists() for p in s.outputs)
            and s.kind not in forced
            and not set(stale).intersection(s.deps)
        ):
            stale.append(s.key)
    return stale


@contextlib.contextmanager
def _reported(plan: Plan, stage: Stage, adapter: Any, building: bool) -> Iterator[None]:
    """Errors of a stage named in the pipeline file's terms.

    A parameter's error (a field, no file) becomes the file and the key it came
    from (``demo.toml: materials.towel.analyze.keep: ...``); while ``building``
    the parameters, any other input error is prefixed with the file and the
    stage (a running stage's own errors name their files already).
    """
    try:
        yield
    except InputError as exc:
        if exc.file is None and exc.field is not None:
            key = adapter.keys.get(exc.field, exc.field)
            raise InputError(
                str(plan.path), exc.problem, field=f"{stage.section}.{key}", value=exc.value
            ) from None
        if not building:
            raise
        raise InputError(
            str(plan.path), f"stage {stage.key}: {exc}", field=None, value=exc.value
        ) from None


def _validated(plan: Plan, adapters: dict, keys: list[str]) -> dict[str, Any]:
    """Build every stale stage's parameter dataclass; errors name the pipeline file."""
    built = {}
    for key in keys:
        stage = plan.stage(key)
        with _reported(plan, stage, adapters[stage.kind], building=True):
            built[key] = adapters[stage.kind].build(stage, plan)
    return built


def run_plan(
    plan: Plan,
    adapters: dict,
    force: str | None = None,
    progress: ProgressFn | None = None,
    log: Callable[[str], None] | None = None,
    warm_ahead: bool = True,
) -> dict[str, Any]:
    """Run the stages that need it.

    Parameters
    ----------
    adapters : stage kind -> :class:`~hdt_pipeline.pipeline.stages.StageAdapter`
    force : a stage kind; that kind and everything after it in pipeline order rerun
    warm_ahead : on a cold numba cache, compile the stages' kernels in a second
        process too, beside this one (:mod:`hdt_pipeline.pipeline.warmup`)

    Returns
    -------
    dict: per stage ``{"status": "ran"|"cached", "seconds", "summary"}`` (a cached stage
    also ``seconds_when_ran``: its seconds in the run that made it), plus totals.

    Every stage that will run is validated first: a bad parameter fails with
    nothing created or run.
    """
    t_all = time.perf_counter()
    state = _read_state(plan.workdir)
    stamp = stamps(plan)
    stale = stale_stages(plan, state, stamp, force)
    params = _validated(plan, adapters, stale)
    if plan.digest is not None and state.get(VALIDATED_KEY) != plan.digest:
        # the next run of this same document skips the schema check (config.load_pipeline)
        state[VALIDATED_KEY] = plan.digest
        if plan.workdir.is_dir():
            atomic.write_bytes(plan.workdir / STATE_FILE, canonical_json(state))
    result: dict[str, Any] = {"stages": {}, "skipped_materials": list(plan.skipped_materials)}
    kinds = [plan.stage(k).kind for k in stale] if warm_ahead else []
    with warmup.ahead(kinds) as reached:
        for s in plan.stages:
            if s.key not in stale:
                prev = state[s.key]
                result["stages"][s.key] = {
                    "status": "cached",
                    "seconds": 0.0,
                    "seconds_when_ran": prev.get("seconds"),
                    "summary": prev.get("summary", {}),
                }
                if log:
                    log(f"{s.key}: up to date")
                continue
            if log:
                log(f"{s.key}: running")
            reached(s.kind)
            plan.workdir.mkdir(parents=True, exist_ok=True)
            t0 = time.perf_counter()
            with _reported(plan, s, adapters[s.kind], building=False):
                summary = adapters[s.kind].run(s, plan, params[s.key], progress)
            seconds = time.perf_counter() - t0
            state[s.key] = {"stamp": stamp[s.key], "summary": summary, "seconds": seconds}
            atomic.write_bytes(plan.workdir / STATE_FILE, canonical_json(state))
            result["stages"][s.key] = {"status": "ran", "seconds": seconds, "summary": summary}
    result["seconds"] = time.perf_counter() - t_all
    result["ran"] = [k for k, v in result["stages"].items() if v["status"] == "ran"]
    result["cached"] = [k for k, v in result["stages"].items() if v["status"] == "cached"]
    return result
