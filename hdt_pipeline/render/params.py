"""Parameters of ``hdt render``: one frozen dataclass, validated on creation."""

from __future__ import annotations

import math

from ..colour_names import DEFAULT_DISPLAY, DEFAULT_VIEW
from ..errors import ParameterError
from ..lookup.registry import INTERPOLATIONS
from ..params import MAX_SIZE, param, parameters, validate_fields

ANGLE_MODES = ("vertex", "pixel")
#: Most samples per pixel.
MAX_SAMPLES = 64


@parameters
class RenderParams:
    """Parameters of :func:`~hdt_pipeline.render.render`."""

    width: int = param(512, "image width in pixels", lo=1, hi=MAX_SIZE, integer=True)
    height: int = param(512, "image height in pixels", lo=1, hi=MAX_SIZE, integer=True)
    interp: str = param(
        "cubic",
        "condition interpolation (see hdt_pipeline.lookup.conditions and .rings)",
        choices=INTERPOLATIONS,
        notes="The default by the accuracy and time table of ``hdt bench render``\n"
        "(``BENCHMARKS.md``): cubic (the view turned half way with each light tap,\n"
        "``docs/interpolation.md``) has 0.2-0.5 of barycentric's error on the ring grids\n"
        "at 2.5x its frame time; cubic-absolute 0.35-0.7 at 1.7x. Both need directions\n"
        "on theta rings and every view-light pair; a store that has not says so (use\n"
        "``barycentric``, ``idw``).",
    )
    samples: int = param(
        4,
        "samples per pixel, a square (1, 4, 9, ...): stratified on an s x s grid of "
        "sub-pixel centres, box-filtered",
        lo=1,
        hi=MAX_SAMPLES,
        integer=True,
        metavar="N",
        notes="1 takes the pixel centre only (a minified texture aliases); the default 4\n"
        "(2 x 2) removes most of it at 4x the shading work (``BENCHMARKS.md``).",
    )
    angles: str = param(
        "vertex",
        "BTF angles from the asset's per-vertex primvars (vertex) or computed per pixel "
        "from geometry, camera and lights (pixel)",
        choices=ANGLE_MODES,
    )
    time: float | None = param(
        None, "USD time code (default: the earliest time sample)", metavar="T"
    )
    display: str = param(DEFAULT_DISPLAY, "OCIO display of the PNG")
    view: str = param(DEFAULT_VIEW, "OCIO view of the PNG")

    def __post_init__(self) -> None:
        validate_fields(self)
        if math.isqrt(self.samples) ** 2 != self.samples:
            raise ParameterError(
                "samples", f"expected a square (1, 4, 9, 16, ...), got {self.samples}"
            )
