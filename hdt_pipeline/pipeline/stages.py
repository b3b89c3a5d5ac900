"""The stage runners ``hdt run`` calls: each turns a planned :class:`Stage` into a call
of the stage's public function. Imports happen inside, so planning stays cheap.
"""

from __future__ import annotations

from pathlib import Path

from ..progress import ProgressFn
from .config import Plan, Stage


def _store(plan: Plan, stage: Stage) -> Path:
    return plan.workdir / "materials" / stage.key.split("/")[0] / "store.hdt"


def run_capture(stage: Stage, plan: Plan, progress: ProgressFn | None) -> dict:
    from ..capture import capture

    p = stage.params
    return capture(
        p["material"],
        p["grid"],
        p["size"],
        stage.outputs[0],
        fmt=p.get("format", "exr"),
        seed=p.get("seed", 0),
        progress=progress,
    )


def run_ingest(stage: Stage, plan: Plan, progress: ProgressFn | None) -> dict:
    from ..ingest import IngestParams, ingest

    p = dict(stage.params)
    source = p.pop("source")
    return ingest(source, stage.outputs[0], IngestParams(**p), progress=progress)


def run_analyze(stage: Stage, plan: Plan, progress: ProgressFn | None) -> dict:
    from ..analysis import AnalysisParams, analyze

    return analyze(_store(plan, stage), AnalysisParams(**stage.params), progress=progress)


def run_synthesize(stage: Stage, plan: Plan, progress: ProgressFn | None) -> dict:
    from ..synthesis import SynthesisParams, synthesize

    p = dict(stage.params)
    name = p.pop("name")
    if "size" in p:
        p["width"], p["height"] = p.pop("size")
    return synthesize(_store(plan, stage), SynthesisParams(**p), name, progress=progress)


def run_map(stage: Stage, plan: Plan, progress: ProgressFn | None) -> dict:
    from ..mapping import Light, MapParams, map_mesh

    p = dict(stage.params)
    mesh, store = p.pop("mesh"), p.pop("store")
    lights = tuple(
        Light("distant", tuple(li["dir"]), li.get("intensity", 1.0))
        if "dir" in li
        else Light("sphere", tuple(li["pos"]), li.get("intensity", 1.0))
        for li in p.pop("lights", [])
    )
    if "usd_scene" in p:
        p["scene"] = p.pop("usd_scene")
    for key in ("camera_pos", "camera_target", "camera_up"):
        if key in p:
            p[key] = tuple(p[key])
    return map_mesh(mesh, store, MapParams(lights=lights, **p), stage.outputs[0], progress)


def run_render(stage: Stage, plan: Plan, progress: ProgressFn | None) -> dict:
    from ..render import RenderParams, render

    p = dict(stage.params)
    asset = p.pop("asset")
    exr, png = stage.outputs
    return render(asset, RenderParams(**p), exr, png, progress=progress)


#: stage kind -> runner; the pipeline's single dispatch table.
STAGE_RUNNERS = {
    "capture": run_capture,
    "ingest": run_ingest,
    "analyze": run_analyze,
    "synthesize": run_synthesize,
    "map": run_map,
    "render": run_render,
}
