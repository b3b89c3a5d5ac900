"""Parameters of ``hdt map`` and ``hdt bake``: frozen dataclasses, validated on creation."""

from __future__ import annotations

from ..asset.scene import Light, look_at
from ..errors import ParameterError
from ..params import param, parameters, validate_fields

#: Vertical field of view in degrees of a command-line or default camera.
DEFAULT_FOV_DEG = 40.0
UNWRAP_MODES = ("auto", "always", "never")
#: Pixels along the longer side of a baked texture: the range and the default.
BAKE_SIZE = {"lo": 16, "hi": 8192, "integer": True}
DEFAULT_BAKE_SIZE = 1024


@parameters
class MapParams:
    """Parameters of :func:`~hdt_pipeline.mapping.map_mesh`."""

    synthesis: str = param(
        "none", 'synthesis group whose source map is the tile; "none": the exemplar'
    )
    scene: str | None = param(None, "USD scene with a camera and/or lights to map for")
    camera_pos: tuple[float, float, float] | None = param(
        None,
        "camera position (replaces the scene's camera)",
        notes="None: the scene's camera, else the default framing (from +Z, the whole\n"
        "mesh in view).",
    )
    camera_target: tuple[float, float, float] | None = param(
        None, "the point the camera looks at (default: the centre of the mesh's bounding box)"
    )
    camera_up: tuple[float, float, float] = param((0.0, 1.0, 0.0), "up direction of the camera")
    fov: float = param(
        DEFAULT_FOV_DEG,
        "vertical field of view in degrees of a command-line or default camera",
        lo=0.0,
        hi=179.0,
        lo_open=True,
    )
    lights: tuple[Light, ...] = param(
        (),
        "lights replacing the scene's; none at all: one distant light from the camera",
        flag="--light-dir",
        cli=False,
    )
    tile_size: float | None = param(
        None,
        "world units one tile covers",
        lo=0.0,
        lo_open=True,
        notes="None: existing UVs keep [0, 1] = one tile; unwrapped meshes get\n"
        "sqrt(surface area) / 4.",
    )
    unwrap: str = param(
        "auto",
        "auto: xatlas only when the mesh has no UVs; never: no UVs is an error",
        choices=UNWRAP_MODES,
    )
    bake_size: int = param(
        DEFAULT_BAKE_SIZE, "baked preview texture size (longer side, pixels)", **BAKE_SIZE
    )
    meters_per_unit: float | None = param(
        None,
        "stage metersPerUnit (default: the input's (USD), else 1)",
        lo=0.0,
        lo_open=True,
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        if (self.camera_target is not None) and self.camera_pos is None:
            raise ParameterError("camera_target", "needs camera_pos")
        if self.camera_pos is not None and self.camera_target is not None:
            look_at(self.camera_pos, self.camera_target, self.camera_up)  # fails here, not in map
        for light in self.lights:
            if not isinstance(light, Light):
                raise ParameterError("lights", f"expected Light objects, got {light!r}")


@parameters
class BakeParams:
    """Parameters of :func:`~hdt_pipeline.mapping.bake_asset`."""

    size: int = param(DEFAULT_BAKE_SIZE, "pixels along the longer side", **BAKE_SIZE)
    time: float | None = param(None, "camera time code (default: the first sample)", metavar="T")

    def __post_init__(self) -> None:
        validate_fields(self)
