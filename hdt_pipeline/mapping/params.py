"""Parameters of ``hdt map`` and ``hdt bake``: frozen dataclasses, validated on creation."""

from __future__ import annotations

from ..asset.scene import Light, look_at
from ..errors import ParameterError
from ..params import as_dict, param, parameters, validate_fields

#: Vertical field of view in degrees of a command-line or default camera.
DEFAULT_FOV_DEG = 40.0
UNWRAP_MODES = ("auto", "always", "never")
#: an unwrapped mesh without --tile-size: the tile is sqrt(surface area) / this
DEFAULT_TILES_ACROSS = 4.0
#: Pixels along the longer side of a baked texture: the range and the default.
BAKE_SIZE = {"lo": 16, "hi": 8192, "integer": True}
DEFAULT_BAKE_SIZE = 1024


@parameters
class MapParams:
    """Parameters of :func:`~hdt_pipeline.mapping.map_mesh`."""

    synthesis: str = param(
        "none", 'synthesis group whose source map is the tile; "none": the exemplar'
    )
    flatten: bool = param(
        False,
        "USD input: write one self-contained asset (the targeted meshes merged, triangulated, "
        "Y up) instead of an override layer over the input",
    )
    prims: str | None = param(
        None,
        "USD input: the meshes to map, comma-separated path patterns (/World/seat*); "
        "a pattern naming a group takes its meshes",
        notes="None: every mesh (or those bound to --material).",
    )
    material: str | None = param(
        None,
        "USD input: map the meshes (or GeomSubsets) bound to this material of the asset "
        "(/World/Looks/Fabric); our material replaces its binding there",
    )
    scene: str | None = param(None, "USD scene with a camera and/or lights to map for")
    camera_prim: str | None = param(
        None,
        "a UsdGeomCamera of the USD input to map for (its time samples too)",
        flag="--camera",
        metavar="PRIM",
    )
    light_prims: str | None = param(
        None,
        "USD input: its DistantLight/SphereLight prims to map for, comma-separated",
        flag="--light-prims",
        metavar="PRIMS",
    )
    camera_pos: tuple[float, float, float] | None = param(
        None,
        "camera position, in the input's own world frame (its up axis and units)",
        notes="None: --camera, the scene's camera, else the default framing (the whole\n"
        "mesh in view from the front: +Z for a Y-up input, -Y for a Z-up one).",
    )
    camera_target: tuple[float, float, float] | None = param(
        None, "the point the camera looks at (default: the centre of the mesh's bounding box)"
    )
    camera_up: tuple[float, float, float] | None = param(
        None, "up direction of the camera (default: the input's up axis)"
    )
    fov: float = param(
        DEFAULT_FOV_DEG,
        "vertical field of view in degrees of a command-line or default camera",
        lo=0.0,
        hi=179.0,
        lo_open=True,
    )
    lights: tuple[Light, ...] = param(
        (),
        "lights replacing the scene's, in the input's own world frame (its up axis and "
        "units); none at all: one distant light from the camera",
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
        if self.camera_pos is not None and self.camera_prim is not None:
            raise ParameterError("camera_prim", "give either a camera prim or camera_pos")
        if self.light_prims is not None and self.lights:
            raise ParameterError("light_prims", "give either light prims or lights")
        if self.camera_pos is not None and self.camera_target is not None:
            up = (0.0, 1.0, 0.0) if self.camera_up is None else self.camera_up
            look_at(self.camera_pos, self.camera_target, up)  # fails here, not in map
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


def params_summary(params: MapParams) -> dict:
    """The parameters as JSON-ready values (the lights as dicts)."""
    d = as_dict(params)
    d["lights"] = [as_dict(li) for li in params.lights]
    return d
