"""A sequence of frames (``hdt render --frames A:B``): one task per frame on the compute engine.

Each frame is :func:`~.render.render` of the asset at one USD time code,
written to the output name with the frame number before the suffix
(``shot.exr`` -> ``shot.0012.exr``), atomically, by the task that rendered
it; only its summary returns. The engine is the enclosing
:func:`hdt_pipeline.compute.session`'s (``--scheduler``, a pipeline's
``[compute]``); a frame's bytes do not depend on where it ran. Memory: one
frame's working set per task (the asset, the store's conditions it reads,
the image).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from ..compute import current
from ..errors import ParameterError
from ..progress import ProgressFn, report
from .params import RenderParams

#: The most frames one command renders.
MAX_FRAMES = 100_000


def parse_frames(spec: str) -> list[int]:
    """The frames of ``A:B`` or ``A:B:STEP`` (integers, B included, STEP >= 1).

    Raises
    ------
    ParameterError : field ``frames``, naming the accepted form.
    """
    parts = spec.split(":")
    try:
        nums = [int(p) for p in parts]
    except ValueError:
        nums = []
    if len(nums) in (2, 3) and (len(nums) == 2 or nums[2] >= 1) and nums[0] <= nums[1]:
        frames = list(range(nums[0], nums[1] + 1, nums[2] if len(nums) == 3 else 1))
        if len(frames) <= MAX_FRAMES:
            return frames
    raise ParameterError(
        "frames",
        f"expected A:B or A:B:STEP (integer time codes, A <= B, STEP >= 1, at most "
        f"{MAX_FRAMES} frames), got {spec!r}",
        value=spec,
    )


def frame_path(path: Path, frame: int) -> Path:
    """``path`` with the frame number (4 digits at least) before its suffix."""
    return path.with_name(f"{path.stem}.{frame:04d}{path.suffix}")


@dataclasses.dataclass(frozen=True)
class _Frame:
    """One task: render the asset at a frame and write its outputs (picklable)."""

    asset: Path
    params: RenderParams
    out_exr: Path
    out_png: Path | None

    def __call__(self, frame: int) -> dict:
        from .render import render

        png = frame_path(self.out_png, frame) if self.out_png else None
        params = dataclasses.replace(self.params, time=float(frame))
        return render(self.asset, params, frame_path(self.out_exr, frame), png)


def render_sequence(
    asset_path: str | Path,
    params: RenderParams,
    frames: list[int],
    out_exr: str | Path,
    out_png: str | Path | None = None,
    progress: ProgressFn | None = None,
) -> dict:
    """Render ``frames`` of an asset, one task per frame (:func:`current` engine).

    Returns
    -------
    JSON-ready summary: frames, the outputs in frame order, the scheduler,
    the frames' pixels covered and the wall time.

    Raises
    ------
    InputError : a bad asset, store or parameter (from the first frame that meets it).
    """
    start = time.perf_counter()
    engine = current()
    task = _Frame(Path(asset_path), params, Path(out_exr), Path(out_png) if out_png else None)
    summaries = []
    for i, summary in enumerate(engine.map(task, frames)):
        summaries.append(summary)
        report(progress, i + 1, len(frames), f"frame {frames[i]}")
    return {
        "asset": str(asset_path),
        "frames": frames,
        "outputs": [s["out"] for s in summaries],
        "scheduler": engine.name,
        "pixels_covered": [s["pixels_covered"] for s in summaries],
        "seconds_total": round(time.perf_counter() - start, 4),
    }
