"""``hdt demo``: the built-in default end to end, with its pictures and report.

Runs ``examples/demo.toml`` (a procedural towel with a large floral print on
the ``medium`` grid, a tileable 512 tile, mapped onto the example cushion) into
``DIR``, then gathers the pictures a person looks at first: the render, the
importance plot of the analysis, the exemplar-vs-tile contact sheet, and
``view.html`` (``hdt view`` of the asset) and ``report.html``, which embeds the
viewer and plots each stage's time, the analysis's error against kept count and
the synthesis metrics, and the feature step's time against kept conditions
(the paper's Fig. 7: :mod:`hdt_pipeline.analysis.kept_timing`, timed on the
run's store; those seconds live in ``report.html``, the returned summary and
``DIR/.hdt-kept-timing.json`` only, like every stage's seconds). A rerun whose
analysis is cached (the same stamp) shows the curve an earlier report measured
on that analysis, as a cached stage shows its seconds when it ran.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from importlib import resources
from pathlib import Path

from .. import atomic
from ..progress import ProgressFn
from .config import Plan, load_pipeline, material_store
from .report import write_report
from .runner import run_plan, stamps
from .stages import STAGE_ADAPTERS

DEMO_PIPELINE = "demo.toml"
#: the viewer page (``hdt view``) the report embeds
VIEWER = "view.html"
#: the Fig. 7 curve last measured in the run folder, with the stamp of the analysis it timed
KEPT_TIMING = ".hdt-kept-timing.json"
#: the Fig. 7 curve's legend, measured now or reused (:func:`kept_timing`)
CURVE_SOURCE = {
    False: "measured for this report",
    True: "measured for an earlier report of this analysis",
}


def examples_dir() -> Path:
    """The examples folder: the packaged copy in a wheel, ``examples/`` in a checkout."""
    packaged = Path(str(resources.files("hdt_pipeline"))) / "_examples"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[2] / "examples"


def kept_timing(plan: Plan, result: dict, analysis: str, store_path: Path) -> tuple[dict, bool]:
    """The Fig. 7 curve of the run's analysis: ``(timing, reused)``.

    Measured (:func:`~hdt_pipeline.analysis.kept_timing.time_against_kept`) and
    kept in :data:`KEPT_TIMING`, unless the analysis stage ``analysis`` was cached
    and that file holds a curve measured on the analysis of the same stamp: then
    that curve (``reused`` True). An unreadable file is measured over.
    """
    from ..analysis.kept_timing import time_against_kept

    path = plan.workdir / KEPT_TIMING
    stamp = stamps(plan)[analysis]
    if result["stages"][analysis]["status"] == "cached" and path.is_file():
        try:
            saved = json.loads(path.read_text())
            if saved["stamp"] == stamp:
                return saved["timing"], True
        except (ValueError, KeyError, TypeError):
            pass  # not a curve this function wrote: measure it again
    timing = time_against_kept(store_path)
    atomic.write_bytes(path, json.dumps({"stamp": stamp, "timing": timing}).encode())
    return timing, False


def run_demo(
    out: str | Path,
    progress: ProgressFn | None = None,
    log: Callable[[str], None] | None = None,
) -> dict:
    """Run the demo pipeline into ``out``; returns the run summary plus the picture paths."""
    from ..store import groups, open_store
    from ..synthesis.sheet import synthesis_sheet
    from ..tiles import source_map

    plan = load_pipeline(examples_dir() / DEMO_PIPELINE, workdir=out)
    result = run_plan(plan, STAGE_ADAPTERS, None, progress, log)
    material = plan.stages[0].key.split("/")[0]
    store_path = material_store(plan.workdir, material)
    synthesis = plan.stage(f"{material}/synthesize").params["name"]
    picture = store_path / groups.ANALYSIS / groups.IMPORTANCE_PICTURE
    shutil.copyfile(picture, plan.workdir / "importance.png")
    store = open_store(store_path)
    synthesis_sheet(
        store,
        source_map(store, synthesis),
        plan.workdir / "contact_sheet.png",
        f"{material}: exemplar | synthesized tileable tile '{synthesis}'",
    )
    render = result["stages"]["render"]["summary"]
    read, total = render.get("conditions_read"), render.get("conditions_total")
    notes = [
        f"Materials defined but not bound in the scene (not processed): "
        f"{', '.join(plan.skipped_materials) or 'none'}.",
        f"The frame touched {read} of {total} captured conditions; only those were read.",
    ]
    pictures = [
        ("render.png", "the cushion rendered by the reference CPU evaluator"),
        ("importance.png", "conditions on the polar plane, coloured by interpolation error"),
        ("contact_sheet.png", "exemplar and synthesized tile under several conditions"),
    ]
    from ..viewer import ViewParams, write_viewer
    from . import report_plots

    write_viewer(plan.workdir / "asset.usda", plan.workdir / VIEWER, ViewParams())
    timing, reused = kept_timing(plan, result, f"{material}/analyze", store_path)
    source = CURVE_SOURCE[reused]
    analysis = result["stages"][f"{material}/analyze"]["summary"]
    stage_seconds = analysis.get("seconds", {}).get("features")
    plots = [
        (report_plots.stage_times(result), "each stage's time, split into its steps"),
        (
            report_plots.kept_error({material: store_path}),
            "reconstruction error against kept count",
        ),
        (report_plots.synthesis_metrics(result), "synthesis metrics per synthesis"),
        (
            report_plots.time_against_kept(
                timing, f"{material} ({analysis.get('method')})", stage_seconds, source
            ),
            "the paper's Fig. 7: time of the feature step synthesis matches on "
            "(read, texel vectors, principal components, distance check) against kept conditions",
        ),
    ]
    measured = zip(timing["counts"], timing["seconds"], strict=True)
    rows = [[k, s, source] for k, s in measured]
    if stage_seconds is not None:
        rows.append([timing["kept"], stage_seconds, "the analysis stage (seconds.features)"])
    write_report(
        plan.workdir / "report.html",
        "hdt_pipeline demo",
        result,
        pictures,
        notes,
        plots=[(png, caption) for png, caption in plots if png is not None],
        viewer=VIEWER,
        tables=[("time against kept conditions", ["kept", "seconds", "source"], rows)],
    )
    files = [
        "asset.usda",
        "render.exr",
        "render.png",
        "importance.png",
        "contact_sheet.png",
        VIEWER,
        "report.html",
    ]
    return {
        "out": str(plan.workdir),
        "files": files,
        "conditions_read": read,
        "conditions_total": total,
        "skipped_materials": list(plan.skipped_materials),
        "ran": result["ran"],
        "cached": result["cached"],
        "seconds": result["seconds"],
        "stage_seconds": {k: v["seconds"] for k, v in result["stages"].items()},
        "time_against_kept": {**timing, "reused": reused},
    }
