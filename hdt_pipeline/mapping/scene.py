"""The camera and lights a mapping is computed for: from the command line or a USD scene.

The types and their conventions are :class:`hdt_pipeline.asset.Camera` and
:class:`hdt_pipeline.asset.Light` (USD's frame; a distant light's vector points
towards the light).

Precedence: a camera given on the command line replaces the scene's camera;
lights given on the command line replace the scene's lights. Without any
camera, the mesh is framed from +Z (front) with a 40 degree vertical field
of view; without any light, one distant light shines from the camera
direction. A ``--scene`` without a camera is therefore not an error.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..asset import Camera, Light, look_at
from ..asset.reader import usd_error
from ..asset.scene import camera_from_prim, light_from_prim
from ..errors import MeshError
from .params import DEFAULT_FOV_DEG

#: the camera sits this much farther than the distance that just fits the bounding sphere
FRAMING_MARGIN = 1.1


@dataclasses.dataclass(frozen=True)
class SceneChoice:
    """What the angles are computed for: one camera and one or more lights.

    ``camera_source`` / ``lights_source`` say where each came from:
    "cli", "default" or the scene file's path.
    """

    camera: Camera
    lights: tuple[Light, ...]
    camera_source: str
    lights_source: str
    ignored_lights: tuple[str, ...] = ()


def default_camera(points: np.ndarray, fov_deg: float = DEFAULT_FOV_DEG) -> Camera:
    """Frame the mesh's bounding sphere from +Z (front), Y up."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    center = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-9)
    dist = FRAMING_MARGIN * radius / math.sin(math.radians(fov_deg) / 2.0)
    pos = center + np.array([0.0, 0.0, dist])
    return Camera(matrices=look_at(pos, center, (0.0, 1.0, 0.0))[None], vfov=np.radians(fov_deg))


def read_scene(path: str | Path) -> tuple[Camera | None, list[Light], list[str]]:
    """Camera and lights of a USD scene (converted to Y up).

    The first UsdGeomCamera in traversal order is used, with a time sample
    wherever its transform (or an ancestor's) has one; its clipping range is
    dropped (the asset's camera frames the mapped mesh). UsdLuxDistantLight
    and UsdLuxSphereLight are read (intensity x 2^exposure, colour); other
    lights are returned by path in the third element and otherwise ignored.

    Raises
    ------
    MeshError : the file is missing or not a USD stage, or its camera is unusable.
    """
    from pxr import Usd, UsdGeom, UsdLux

    from .meshio import up_axis_matrix

    path = Path(path)
    if not path.is_file():
        raise MeshError(str(path), "scene file not found", field="--scene")
    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as exc:  # Tf.ErrorException
        raise MeshError(str(path), f"cannot open USD scene: {usd_error(exc)}") from None
    fix = up_axis_matrix(stage)
    camera = None
    lights: list[Light] = []
    ignored: list[str] = []
    for prim in stage.Traverse():
        if camera is None and prim.IsA(UsdGeom.Camera):
            times = sorted(
                {
                    t
                    for p in _self_and_ancestors(prim)
                    if p.IsA(UsdGeom.Xformable)
                    for t in UsdGeom.Xformable(p).GetTimeSamples()
                }
            )
            codes = [Usd.TimeCode(t) for t in times] or [Usd.TimeCode.Default()]
            cam = camera_from_prim(str(path), prim, codes, fix)
            camera = Camera(cam.matrices, cam.vfov, tuple(float(t) for t in times))
        elif prim.HasAPI(UsdLux.LightAPI):
            light = light_from_prim(prim, Usd.TimeCode.Default(), fix)
            if light is None:
                ignored.append(str(prim.GetPath()))
            else:
                lights.append(light)
    return camera, lights, ignored


def _self_and_ancestors(prim):
    while prim and not prim.IsPseudoRoot():
        yield prim
        prim = prim.GetParent()
