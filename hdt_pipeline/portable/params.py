"""Parameters of ``hdt package --target osl``: one frozen dataclass, validated on creation."""

from __future__ import annotations

from ..params import param, parameters, validate_fields

#: default and range of the direction maps' edge (texels); the error per size: BENCHMARKS.md
MAP_SIZE = {"lo": 16, "hi": 2048, "integer": True}


@parameters
class PortableParams:
    """Parameters of :func:`~hdt_pipeline.portable.write_portable`."""

    map_size: int = param(
        256, "edge of the view and light lookup maps over the hemisphere (texels)", **MAP_SIZE
    )

    def __post_init__(self) -> None:
        validate_fields(self)
