"""The stage adapters ``hdt run`` calls.

Each kind has two functions: ``build(stage, plan)`` turns the planned stage's
parameters into the stage's frozen parameter dataclass (validating them: the
runner builds every stage that will run before running any, so a bad value
fails before anything is written), and ``run(stage, plan, params, progress)``
calls the stage's public function; ``keys`` names the pipeline keys that
``build`` renames to a differently named field (so an error on the field is
reported on the file's key). Imports happen inside, so planning and a fully
cached rerun stay cheap.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..progress import ProgressFn
from .config import Plan, Stage, material_store


def _store(plan: Plan, stage: Stage) -> Path:
    return material_store(plan.workdir, stage.key.split("/")[0])


def build_capture(stage: Stage, plan: Plan) -> Any:
    from ..capture import CaptureParams

    return CaptureParams(**stage.params)


def run_capture(stage: Stage, plan: Plan, params: Any, progress: ProgressFn | None) -> dict:
    from ..capture import capture

    return capture(params, stage.outputs[0], progress)


def build_ingest(stage: Stage, plan: Plan) -> Any:
    from ..ingest import IngestParams

    return IngestParams(**{k: v for k, v in stage.params.items() if k != "source"})


def run_ingest(stage: Stage, plan: Plan, params: Any, progress: ProgressFn | None) -> dict:
    from ..ingest import ingest

    return ingest(stage.params["source"], stage.outputs[0], params, progress=progress)


def build_analyze(stage: Stage, plan: Plan) -> Any:
    from ..analysis import AnalysisParams

    return AnalysisParams(**stage.params)


def run_analyze(stage: Stage, plan: Plan, params: Any, progress: ProgressFn | None) -> dict:
    from ..analysis import analyze

    return analyze(_store(plan, stage), params, progress=progress)


def build_synthesize(stage: Stage, plan: Plan) -> Any:
    from ..synthesis import SynthesisParams

    p = {k: v for k, v in stage.params.items() if k != "name"}
    if "size" in p:
        p["width"], p["height"] = p.pop("size")
    return SynthesisParams(**p)


def run_synthesize(stage: Stage, plan: Plan, params: Any, progress: ProgressFn | None) -> dict:
    from ..synthesis import synthesize

    return synthesize(_store(plan, stage), params, stage.params["name"], progress=progress)


def build_map(stage: Stage, plan: Plan) -> Any:
    from ..asset import Light
    from ..errors import ParameterError
    from ..mapping import MapParams

    p = {k: v for k, v in stage.params.items() if k not in ("mesh", "store")}
    lights = []
    for i, li in enumerate(p.pop("lights", [])):
        key = "dir" if "dir" in li else "pos"
        try:
            lights.append(
                Light(
                    "distant" if key == "dir" else "sphere",
                    tuple(li[key]),
                    li.get("intensity", 1.0),
                )
            )
        except ParameterError as exc:
            field = key if exc.field == "vector" else exc.field
            raise ParameterError(f"lights.{i}.{field}", exc.problem, value=exc.value) from None
    lights = tuple(lights)
    if "usd_scene" in p:
        p["scene"] = p.pop("usd_scene")
    for key in ("camera_pos", "camera_target", "camera_up"):
        if key in p:
            p[key] = tuple(p[key])
    return MapParams(lights=lights, **p)


def run_map(stage: Stage, plan: Plan, params: Any, progress: ProgressFn | None) -> dict:
    from ..mapping import map_mesh

    p = stage.params
    return map_mesh(p["mesh"], p["store"], params, stage.outputs[0], progress)


def build_render(stage: Stage, plan: Plan) -> Any:
    from ..render import RenderParams

    return RenderParams(**{k: v for k, v in stage.params.items() if k != "asset"})


def run_render(stage: Stage, plan: Plan, params: Any, progress: ProgressFn | None) -> dict:
    from ..render import render

    exr, png = stage.outputs
    return render(stage.params["asset"], params, exr, png, progress=progress)


@dataclasses.dataclass(frozen=True)
class StageAdapter:
    """How the runner validates (``build``) and executes (``run``) one stage kind."""

    build: Callable[[Stage, Plan], Any]
    run: Callable[[Stage, Plan, Any, ProgressFn | None], dict]
    keys: dict[str, str] = dataclasses.field(default_factory=dict)


#: stage kind -> adapter; the pipeline's single dispatch table.
STAGE_ADAPTERS = {
    "capture": StageAdapter(build_capture, run_capture),
    "ingest": StageAdapter(build_ingest, run_ingest),
    "analyze": StageAdapter(build_analyze, run_analyze),
    "synthesize": StageAdapter(
        build_synthesize, run_synthesize, {"width": "size", "height": "size"}
    ),
    "map": StageAdapter(build_map, run_map, {"scene": "usd_scene", "lights": "lights"}),
    "render": StageAdapter(build_render, run_render),
}
