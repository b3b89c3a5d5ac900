"""``hdt bench capture``: the procedural capture, rendering against writing.

Full run: towel on ``paper127`` at 128 px (16,129 EXR files), target under 60 s.
Quick run: ``coarse`` at 64 px. The speed check is a ratio measured in the same
run: the whole capture against doing its two parts back to back in the
plainest way, rendering in process and then writing the same number of images
in a serial OpenImageIO loop. The kernels are loaded (JIT cache) before any
timing.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from hdt_pipeline.capture import CaptureParams, capture, preview_sheet, render_conditions
from hdt_pipeline.capture.render import iter_render
from hdt_pipeline.capture.writer import EXR_METADATA
from hdt_pipeline.grids import grid
from hdt_pipeline.progress import ProgressFn

from . import BenchResult, Table

#: capture total / (render only + plain write loop) must stay under this; the
#: quick run lasts under a second, where fixed costs (manifest validation,
#: replacing the previous directory, tagging every file) weigh more.
MAX_RATIO = {False: 1.25, True: 2.0}
TARGET_SECONDS = 60.0


def _plain_write_loop(image: np.ndarray, count: int, folder: Path) -> float:
    """Seconds to write ``image`` ``count`` times as half-float EXR, one after another,
    compressed as the capture's (``writer.EXR_METADATA``)."""
    folder.mkdir(parents=True, exist_ok=True)
    h, w, c = image.shape
    px = np.ascontiguousarray(image, dtype=np.float32)
    t0 = time.perf_counter()
    for i in range(count):
        path = str(folder / f"{i}.exr")
        spec = oiio.ImageSpec(w, h, c, oiio.HALF)
        spec.attribute("compression", EXR_METADATA["compression"])
        out = oiio.ImageOutput.create(path)
        out.open(path, spec)
        out.write_image(px)
        out.close()
    seconds = time.perf_counter() - t0
    shutil.rmtree(folder, ignore_errors=True)
    return seconds


def _render_only(grid_name: str, size: int) -> tuple[float, np.ndarray]:
    """Seconds to render every condition without writing, and one image."""
    t0 = time.perf_counter()
    first = None
    for _, images in iter_render("towel", grid(grid_name), size):
        first = images[0] if first is None else first
    return time.perf_counter() - t0, first


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    grid_name, size = ("coarse", 64) if quick else ("paper127", 128)
    repeats = 3 if quick else 1  # the quick run is short enough to take the best of three
    out = workdir / f"towel-{grid_name}-{size}"
    render_conditions("towel", np.zeros((1, 4)), 16)  # load the compiled kernels
    params = CaptureParams("towel", grid_name, size)
    runs = [capture(params, out, progress) for _ in range(repeats)]
    s = min(runs, key=lambda r: r["seconds"])
    n = s["conditions"]
    render_s, image = min(
        (_render_only(grid_name, size) for _ in range(repeats)), key=lambda t: t[0]
    )
    baseline_s = min(_plain_write_loop(image, n, workdir / "plain-oiio") for _ in range(repeats))
    shutil.rmtree(out, ignore_errors=True)
    ratio = s["seconds"] / (render_s + baseline_s)
    sheet = preview_sheet(["towel", "weave", "leather"], size, workdir / "contact_sheet.png")
    table = Table(
        title=f"capture towel, {grid_name} at {size} px ({n} EXR files)",
        columns=["step", "seconds", "conditions/s", "note"],
        rows=[
            ["capture (render + write)", s["seconds"], n / s["seconds"], f"{s['workers']} proc"],
            ["  render, summed over workers", s["render_seconds"], "", ""],
            ["  write, summed over workers", s["write_seconds"], "", ""],
            ["render only, in process", render_s, n / render_s, "no files"],
            ["plain OIIO write loop", baseline_s, n / baseline_s, "baseline, serial"],
            [
                "ratio capture / (render only + plain loop)",
                ratio,
                "",
                f"target <= {MAX_RATIO[quick]}",
            ],
        ],
        note=(
            "Wall-clock seconds on a shared machine (quick: best of 3); the ratio is what the"
            " check judges. Render and write seconds are summed over the worker processes."
        ),
    )
    limit = MAX_RATIO[quick]
    checks = {f"capture within {limit}x of render + plain OIIO write loop": ratio <= limit}
    if not quick:
        checks[f"paper127 at 128 px under {TARGET_SECONDS:.0f} s"] = s["seconds"] < TARGET_SECONDS
    return BenchResult(stage="capture", tables=[table], checks=checks, plots=[str(sheet)])
