"""The camera and lights a mapping is computed for: from the command line or a USD scene.

The types and their conventions are :class:`hdt_pipeline.asset.Camera` and
:class:`hdt_pipeline.asset.Light` (USD's frame; a distant light's vector points
towards the light).

Frame: the input's own world frame (its up axis and units). A flattened
asset is Y up, so :func:`to_y_up` turns what the user gave in a Z-up input's
frame into the written one.

Precedence: a camera given on the command line (``--camera-pos``, or a camera
prim of the input, ``--camera``) replaces the scene's camera; lights given on
the command line (``--light-dir``/``--light-pos``, or light prims of the
input, ``--light-prims``) replace the scene's lights. Without any camera, the
mesh is framed from the front (+Z for Y up, -Y for Z up) with a 40 degree
vertical field of view; without any light, one distant light shines from the
camera direction. A ``--scene`` without a camera is therefore not an error.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..asset import Camera, Light, look_at
from ..asset.reader import usd_error
from ..asset.scene import camera_from_prim, light_from_prim
from ..errors import MeshError, ParameterError
from .params import DEFAULT_FOV_DEG, MapParams
from .targets import split_list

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

    def summary(self) -> dict:
        """The camera and lights part of a map summary (JSON-ready)."""
        return {
            "camera": {
                "source": self.camera_source,
                "time_samples": len(self.camera.times),
                "fov_deg": self.camera.fov_deg,
            },
            "lights": [
                {"kind": li.kind, "vector": list(li.vector), "intensity": li.intensity}
                for li in self.lights
            ],
            "lights_source": self.lights_source,
            "ignored_lights": list(self.ignored_lights),
        }


#: up axis -> (up vector, the direction the default camera looks from)
FRONT = {"Y": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), "Z": ((0.0, 0.0, 1.0), (0.0, -1.0, 0.0))}


def default_camera(points: np.ndarray, fov_deg: float = DEFAULT_FOV_DEG, up: str = "Y") -> Camera:
    """Frame the mesh's bounding sphere from the front (+Z when Y is up, -Y when Z is)."""
    up_vec, front = FRONT[up]
    lo, hi = points.min(axis=0), points.max(axis=0)
    center = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-9)
    dist = FRAMING_MARGIN * radius / math.sin(math.radians(fov_deg) / 2.0)
    pos = center + dist * np.array(front)
    return Camera(matrices=look_at(pos, center, up_vec)[None], vfov=np.radians(fov_deg))


def to_y_up(light: Light, rotation: np.ndarray) -> Light:
    """``light`` with its vector turned by ``rotation`` (3, 3), row-vector convention."""
    v = np.asarray(light.vector) @ rotation
    return Light(light.kind, tuple(v), light.intensity, light.color)


def transform_times(prim) -> list[float]:
    """The time samples of a prim's transform and its ancestors', sorted."""
    from pxr import UsdGeom

    return sorted(
        {
            t
            for p in _self_and_ancestors(prim)
            if p.IsA(UsdGeom.Xformable)
            for t in UsdGeom.Xformable(p).GetTimeSamples()
        }
    )


def camera_of_prim(file: str, prim, fix: np.ndarray | None = None) -> Camera:
    """The :class:`Camera` of a UsdGeomCamera prim, one matrix per time sample of its
    transform (or its ancestors'); ``fix`` (4, 4) row-vector applied after its world matrix."""
    from pxr import Usd

    times = transform_times(prim)
    codes = [Usd.TimeCode(t) for t in times] or [Usd.TimeCode.Default()]
    cam = camera_from_prim(file, prim, codes, fix)
    return Camera(cam.matrices, cam.vfov, tuple(float(t) for t in times))


def camera_at(file: str, stage, path: str, fix: np.ndarray | None) -> Camera:
    """The camera prim ``path`` of an open stage (MeshError naming it if it is none)."""
    from pxr import UsdGeom

    prim = stage.GetPrimAtPath(path) if path.startswith("/") else None
    if not prim or not prim.IsA(UsdGeom.Camera):
        raise MeshError(file, "is not a UsdGeomCamera of the input", field=path)
    return camera_of_prim(file, prim, fix)


def lights_at(file: str, stage, paths: tuple[str, ...], fix: np.ndarray | None) -> list[Light]:
    """The light prims ``paths`` of an open stage (MeshError naming one that is not a
    DistantLight or SphereLight)."""
    from pxr import Usd

    lights = []
    for path in paths:
        prim = stage.GetPrimAtPath(path) if path.startswith("/") else None
        light = light_from_prim(prim, Usd.TimeCode.Default(), fix) if prim else None
        if light is None:
            raise MeshError(file, "is not a DistantLight or SphereLight of the input", field=path)
        lights.append(light)
    return lights


def read_scene(
    path: str | Path, to_frame: np.ndarray | None = None
) -> tuple[Camera | None, list[Light], list[str]]:
    """Camera and lights of a USD scene, in the frame of the input (Y up when flattened).

    ``to_frame`` (4, 4) row-vector: from Y up to the frame wanted (None: Y up).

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
    if to_frame is not None:
        fix = fix @ to_frame
    camera = None
    lights: list[Light] = []
    ignored: list[str] = []
    for prim in stage.Traverse():
        if camera is None and prim.IsA(UsdGeom.Camera):
            camera = camera_of_prim(str(path), prim, fix)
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


@dataclasses.dataclass(frozen=True)
class Frame:
    """Where the camera and lights the user gave are turned into the frame the asset is
    written in.

    ``up`` : the up axis of the written asset ("Y" or "Z"); ``rotation`` (3, 3) row-vector:
    from the input's frame to the written one (identity unless a Z-up input is flattened);
    ``scene_to_frame`` (4, 4): from Y up (how :func:`.scene.read_scene` reads) to the
    written frame, None when that is Y up; ``stage``/``file``: the USD input, for its camera
    and light prims (None for a mesh file).
    """

    up: str = "Y"
    rotation: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(3))
    scene_to_frame: np.ndarray | None = None
    stage: object | None = None
    file: str = ""


def resolve_scene(params: MapParams, points: np.ndarray, frame: Frame | None = None) -> SceneChoice:
    """The camera and lights to map for (see :mod:`.scene` for the precedence), in the
    frame the asset is written in; ``points`` (V, 3) already in that frame."""
    frame = frame or Frame()
    rot = frame.rotation
    fix = np.eye(4)
    fix[:3, :3] = rot
    cam, lights, ignored = (None, [], [])
    if params.scene:
        cam, lights, ignored = read_scene(params.scene, frame.scene_to_frame)
    if (params.camera_prim or params.light_prims) and frame.stage is None:
        field = "camera_prim" if params.camera_prim else "light_prims"
        raise ParameterError(field, "needs a USD input")
    if params.camera_pos is not None:
        if params.camera_up is None:
            up = np.asarray(FRONT[frame.up][0])
        else:
            up = np.asarray(params.camera_up) @ rot
        pos = np.asarray(params.camera_pos) @ rot
        target = params.camera_target
        if target is None:
            target = 0.5 * (points.min(axis=0) + points.max(axis=0))
        else:
            target = np.asarray(target) @ rot
        matrix = look_at(pos, target, up)
        camera, camera_source = Camera(matrix[None], np.radians(params.fov)), "cli"
    elif params.camera_prim:
        camera = camera_at(frame.file, frame.stage, params.camera_prim, fix)
        camera_source = params.camera_prim
    elif cam is not None:
        camera, camera_source = cam, str(params.scene)
    else:
        camera, camera_source = default_camera(points, params.fov, frame.up), "default"
    if params.lights:
        chosen, lights_source = tuple(to_y_up(li, rot) for li in params.lights), "cli"
    elif params.light_prims:
        paths = split_list(params.light_prims)
        chosen, lights_source = tuple(lights_at(frame.file, frame.stage, paths, fix)), "input"
    elif lights:
        chosen, lights_source = tuple(lights), str(params.scene)
    else:
        center = 0.5 * (points.min(axis=0) + points.max(axis=0))
        towards = camera.positions[0] - center
        if np.linalg.norm(towards) == 0.0:
            towards = np.asarray(FRONT[frame.up][1])
        chosen, lights_source = (Light("distant", tuple(towards)),), "default"
    return SceneChoice(camera, chosen, camera_source, lights_source, tuple(ignored))
