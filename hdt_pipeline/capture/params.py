"""Parameters of ``hdt capture`` and the image formats it writes."""

from __future__ import annotations

import dataclasses

from ..colour_names import LINEAR_REC709, SRGB_REC709
from ..grids import GRID_NAMES
from ..params import MAX_SEED, param, parameters, validate_fields
from .materials import MATERIALS


@dataclasses.dataclass(frozen=True)
class FileFormat:
    """How one image format is written: extension, file pixel type, colour space."""

    ext: str
    dtype: str
    colorspace: str


#: Image side in pixels: the range of ``size``.
MIN_SIZE = 8
MAX_SIZE = 1024
#: Most worker processes a capture starts by default.
MAX_WORKERS = 4

FORMATS = {
    "exr": FileFormat("exr", "half", LINEAR_REC709),
    "png": FileFormat("png", "uint16", SRGB_REC709),
}


@parameters
class CaptureParams:
    """What :func:`~hdt_pipeline.capture.capture` renders: a procedural capture has no input."""

    material: str = param(help="the procedural material", choices=MATERIALS)
    grid: str = param(
        "paper127",
        "the (view, light) grid (see hdt_pipeline.grids.grid)",
        choices=GRID_NAMES,
        metavar="GRID",
    )
    size: int = param(128, "image width = height in pixels", lo=MIN_SIZE, hi=MAX_SIZE, integer=True)
    format: str = param(
        "exr", "exr (half, linear Rec.709) or png (16-bit sRGB)", choices=tuple(FORMATS)
    )
    seed: int = param(0, "varies the pattern's random details", lo=0, hi=MAX_SEED, integer=True)
    workers: int | None = param(
        None,
        "processes that render and write (default: 1 for small jobs, else one per CPU "
        f"up to {MAX_WORKERS}); the files do not depend on it",
        lo=1,
        hi=64,
        integer=True,
    )

    def __post_init__(self) -> None:
        validate_fields(self)
