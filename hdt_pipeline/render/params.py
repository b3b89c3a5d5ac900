"""Parameters of ``hdt render``: one frozen dataclass, validated on creation."""

from __future__ import annotations

from ..colour_names import DEFAULT_DISPLAY, DEFAULT_VIEW
from ..lookup.registry import INTERPOLATIONS
from ..params import MAX_SIZE, param, parameters, validate_fields

ANGLE_MODES = ("vertex", "pixel")


@parameters
class RenderParams:
    """Parameters of :func:`~hdt_pipeline.render.render`."""

    width: int = param(512, "image width in pixels", lo=1, hi=MAX_SIZE, integer=True)
    height: int = param(512, "image height in pixels", lo=1, hi=MAX_SIZE, integer=True)
    interp: str = param(
        "barycentric",
        "condition interpolation (see hdt_pipeline.lookup.conditions)",
        choices=INTERPOLATIONS,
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
