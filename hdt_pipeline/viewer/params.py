"""Parameters of ``hdt view``: one frozen dataclass, validated on creation."""

from __future__ import annotations

from ..params import param, parameters, validate_fields
from ..portable.params import MAP_SIZE


@parameters
class ViewParams:
    """Parameters of :func:`~hdt_pipeline.viewer.write_viewer`."""

    budget: int | None = param(
        None,
        "most conditions the page holds (default: the analysis's kept count); every view "
        "direction times as many light directions as fit",
        lo=1,
        integer=True,
    )
    map_size: int = param(128, "edge of the view and light lookup maps (texels)", **MAP_SIZE)
    synthesis: str | None = param(
        None, "synthesis of a store to show (default: the store's only one; an asset names its own)"
    )
    width: int = param(1024, "canvas width in pixels", lo=16, hi=8192, integer=True)
    height: int = param(768, "canvas height in pixels", lo=16, hi=8192, integer=True)

    def __post_init__(self) -> None:
        validate_fields(self)
