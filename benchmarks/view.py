"""Benchmark of ``hdt view``: the page in headless Chromium (SwiftShader) at 1024 x 768.

Asset
    The demo (``hdt demo``: the towel on the medium grid, 3,025 conditions, 512
    kept, a 512 tile, the cushion, one distant light); ``--quick``: the towel on
    the coarse grid (361 conditions) at 32 px, analysed and synthesized small,
    the same cushion, camera and light.

Measured
    ``hdt view`` (seconds, page size, conditions held) at the default budget
    (the kept count) and, on the quick asset, at every condition; the page's
    load time (navigation to ``hdt.ready``: decoding the embedded arrays,
    uploading the textures, the first frame) and its frame time (the mean of
    5 frames, each waited for) per shape; the canvas at the asset's camera
    and light against ``hdt render --interp barycentric --angles pixel`` at
    1024 x 768: relative RMSE over the covered pixels. Writes
    ``view_vs_render.png``: hdt render | the page | |difference| x 10, a row
    per page; ``view_page.png``: the first page whole (canvas, controls,
    inspector, the list of dropped light directions) as Chromium shows it.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from hdt_pipeline.errors import NotImplementedStage
from hdt_pipeline.images import read_image, write_image
from hdt_pipeline.progress import ProgressFn, report

from . import BenchResult, Table

WIDTH, HEIGHT = 1024, 768
#: exposure (stops) of the comparison, so that the page's 8 bits clip nothing
STOPS = -1.0
FRAMES = 5


def _asset(quick: bool, workdir: Path) -> Path:
    if not quick:
        from hdt_pipeline.pipeline.demo import run_demo

        return Path(run_demo(workdir / "demo")["out"]) / "asset.usda"
    from hdt_pipeline.analysis import AnalysisParams, analyze
    from hdt_pipeline.asset import Light
    from hdt_pipeline.capture import capture_store
    from hdt_pipeline.mapping import MapParams, map_mesh
    from hdt_pipeline.pipeline.demo import examples_dir
    from hdt_pipeline.synthesis import SynthesisParams, synthesize

    store = capture_store(workdir / "towel.hdt", "towel", "coarse", 32)
    analyze(store, AnalysisParams(keep=120, features=8))
    synthesize(store, SynthesisParams(width=64, height=64, method="pixel"), "tile")
    params = MapParams(
        camera_pos=(0.0, 0.42, 0.78),
        lights=(Light("distant", (0.45, 0.8, 0.4), 4.0),),
        tile_size=0.8,
        bake_size=256,
        synthesis="tile",
    )
    out = workdir / "asset.usda"
    map_mesh(examples_dir() / "meshes" / "cushion.obj", store, params, out)
    return out


def _shown(linear: np.ndarray) -> np.ndarray:
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    from hdt_pipeline.render import RenderParams, render
    from hdt_pipeline.viewer import ViewParams, write_viewer
    from hdt_pipeline.viewer.chromium import Browser, canvas_linear, chromium_path, relative_rmse

    if chromium_path() is None:
        raise NotImplementedStage("bench view: chromium is not installed (make browser)")
    report(progress, 0, 3, "asset")
    asset = _asset(quick, workdir)
    ref_exr = workdir / "render.exr"
    params = RenderParams(
        width=WIDTH, height=HEIGHT, interp="barycentric", angles="pixel", samples=1
    )
    render(asset, params, ref_exr)
    ref = read_image(ref_exr).astype(np.float64)
    covered = ref[..., 3] > 0
    want = ref[..., :3] * 2.0**STOPS
    budgets = {"kept count": None} | ({"every condition": 100_000} if quick else {})
    rows, pictures, checks = [], [], {}
    report(progress, 1, 3, "pages")
    for label, budget in budgets.items():
        page = workdir / f"view_{len(rows)}.html"
        t0 = time.perf_counter()
        s = write_viewer(asset, page, ViewParams(budget=budget, width=WIDTH, height=HEIGHT))
        write_s = time.perf_counter() - t0
        with Browser(WIDTH + 40, HEIGHT + 400) as b:
            load_s = b.open(page)
            b.evaluate(f"hdt.setExposure({STOPS})")
            got = canvas_linear(b)
            frames = {}
            for shape in ("mesh", "sphere", "plane"):
                b.evaluate(f"hdt.select('{shape}')")
                frames[shape] = b.evaluate(f"hdt.benchFrames({FRAMES})") / 1000.0
            errors = b.errors()
            if not rows:
                b.evaluate("hdt.select('mesh'); hdt.setExposure(0)")
                b.evaluate("new Promise((ok) => requestAnimationFrame(() => ok()))")
                (workdir / "view_page.png").write_bytes(b.screenshot())
        rel = relative_rmse(got, want, covered)
        pictures.append(np.concatenate([_shown(want), _shown(got), _diff(got, want)], axis=1))
        rows.append(
            [label, s["conditions_held"], s["conditions_total"], s["bytes"] / 1e6, write_s,
             load_s, frames["mesh"], frames["sphere"], frames["plane"], rel, len(errors)]
        )  # fmt: skip
        checks[f"no console errors ({label})"] = not errors
        if s["conditions_held"] == s["conditions_total"]:
            checks["page equals hdt render within 3 % (every condition)"] = rel < 0.03
    report(progress, 2, 3, "picture")
    plot = workdir / "view_vs_render.png"
    write_image(plot, np.concatenate(pictures, axis=0), "sRGB Encoded Rec.709 (sRGB)", "uint8")
    report(progress, 3, 3, "done")
    table = Table(
        f"hdt view: the page in headless Chromium (SwiftShader), {WIDTH} x {HEIGHT}",
        ["budget", "held", "total", "page MB", "write s", "load s", "frame s mesh",
         "frame s sphere", "frame s plane", "rel. RMSE vs hdt render", "console errors"],
        rows,
        "load: navigation to the first frame drawn; frame: the mean of "
        f"{FRAMES} frames each waited for (readPixels); RMSE over the covered pixels "
        "at the asset's camera and light (8-bit canvas, sRGB undone)",
    )  # fmt: skip
    return BenchResult("view", [table], checks, [str(plot), str(workdir / "view_page.png")])


def _diff(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    d = np.clip(np.abs(got - want).mean(axis=-1, keepdims=True) * 10.0, 0.0, 1.0)
    return np.repeat(d, 3, axis=-1)
