"""The camera and lights a mapping is computed for: from the command line or a USD scene.

Matrices follow USD: 4x4, row-vector convention (``p' = p @ M``), the last
row is the translation. A camera looks along its local -Z with +Y up; a
distant light shines along its local -Z (so +Z points from the surface
towards it); a sphere light sits at its translation.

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

from ..errors import MeshError, ParameterError
from ..params import check_choice, check_range

LIGHT_KINDS = ("distant", "sphere")
DEFAULT_FOV_DEG = 40.0
#: the camera sits this much farther than the distance that just fits the bounding sphere
FRAMING_MARGIN = 1.1


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(v))
    if not np.isfinite(v).all() or n == 0.0:
        raise ParameterError(what, f"expected a finite non-zero vector, got {tuple(v)}")
    return v / n


def look_at(pos, target, up) -> np.ndarray:
    """World matrix (4, 4) float64 of a camera at ``pos`` looking at ``target``.

    Raises
    ------
    ParameterError : pos == target, or up parallel to the view direction.
    """
    pos = np.asarray(pos, dtype=np.float64)
    z = -_unit(np.asarray(target, dtype=np.float64) - pos, "--camera-target")
    up = _unit(up, "--camera-up")
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-9:
        raise ParameterError("--camera-up", "is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3], m[3, :3] = x, y, z, pos
    return m


def frame_towards(direction) -> np.ndarray:
    """Rotation matrix (4, 4) whose local +Z is ``direction`` (for distant lights)."""
    z = _unit(direction, "light direction")
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = x, np.cross(z, x), z
    return m


@dataclasses.dataclass(frozen=True)
class Camera:
    """A perspective camera, possibly animated.

    Attributes
    ----------
    matrices : (T, 4, 4) float64 world matrices, one per time sample (T = 1 if static)
    times : tuple of float, the time codes of the samples; empty when static
    fov_deg : float, vertical field of view in degrees, (0, 180)
    """

    matrices: np.ndarray
    times: tuple[float, ...] = ()
    fov_deg: float = DEFAULT_FOV_DEG

    def __post_init__(self) -> None:
        check_range("--fov", self.fov_deg, 0.0, 179.0, lo_open=True)
        m = np.asarray(self.matrices, dtype=np.float64).reshape(-1, 4, 4)
        if self.times and len(self.times) != m.shape[0]:
            raise ParameterError("camera", "one matrix per time sample expected")
        object.__setattr__(self, "matrices", m)

    @property
    def positions(self) -> np.ndarray:
        """(T, 3) float64 camera positions."""
        return self.matrices[:, 3, :3]

    @property
    def animated(self) -> bool:
        return len(self.times) > 1


@dataclasses.dataclass(frozen=True)
class Light:
    """A distant light (``vector`` = unit direction from the surface towards it) or a
    sphere light (``vector`` = position). ``intensity`` (>= 0, default 1): the
    irradiance at normal incidence; for a sphere light at distance 1, falling
    off as 1/d^2.
    """

    kind: str
    vector: tuple[float, float, float]
    intensity: float = 1.0

    def __post_init__(self) -> None:
        check_choice("light kind", self.kind, LIGHT_KINDS)
        check_range("--light-intensity", self.intensity, 0.0)
        v = np.asarray(self.vector, dtype=np.float64).reshape(3)
        if self.kind == "distant":
            v = _unit(v, "--light-dir")
        elif not np.isfinite(v).all():
            raise ParameterError("--light-pos", f"expected a finite position, got {tuple(v)}")
        object.__setattr__(self, "vector", tuple(float(x) for x in v))

    def directions(self, points: np.ndarray) -> np.ndarray:
        """(V, 3) float64 direction from each point towards the light (not unit for sphere)."""
        points = np.asarray(points, dtype=np.float64)
        v = np.asarray(self.vector, dtype=np.float64)
        if self.kind == "sphere":
            return v[None, :] - points
        return np.ascontiguousarray(np.broadcast_to(v, points.shape))

    def irradiance(self, points: np.ndarray) -> np.ndarray:
        """(V,) float64 irradiance at normal incidence at each point."""
        points = np.asarray(points, dtype=np.float64)
        if self.kind == "distant":
            return np.full(points.shape[0], self.intensity)
        d2 = np.sum((np.asarray(self.vector)[None, :] - points) ** 2, axis=1)
        return self.intensity / np.maximum(d2, 1e-12)


@dataclasses.dataclass(frozen=True)
class Scene:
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
    return Camera(matrices=look_at(pos, center, (0.0, 1.0, 0.0))[None], fov_deg=fov_deg)


def read_scene(path: str | Path) -> tuple[Camera | None, list[Light], list[str]]:
    """Camera and lights of a USD scene (converted to Y up).

    The first UsdGeomCamera in traversal order is used, with a time sample
    wherever its transform (or an ancestor's) has one. UsdLuxDistantLight
    and UsdLuxSphereLight are read (intensity x 2^exposure); other lights are
    returned by path in the third element and otherwise ignored.

    Raises
    ------
    MeshError : the file is missing or not a USD stage.
    """
    from pxr import Usd, UsdGeom, UsdLux

    from .meshio import up_axis_matrix, usd_error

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

    def world(prim, time) -> np.ndarray:
        xf = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time)
        return np.array(xf) @ fix

    for prim in stage.Traverse():
        if camera is None and prim.IsA(UsdGeom.Camera):
            cam = UsdGeom.Camera(prim)
            times = sorted(
                {
                    t
                    for p in _self_and_ancestors(prim)
                    if p.IsA(UsdGeom.Xformable)
                    for t in UsdGeom.Xformable(p).GetTimeSamples()
                }
            )
            codes = [Usd.TimeCode(t) for t in times] or [Usd.TimeCode.Default()]
            focal = float(cam.GetFocalLengthAttr().Get())
            aperture = float(cam.GetVerticalApertureAttr().Get())
            if not (focal > 0.0 and aperture > 0.0):
                raise MeshError(
                    str(path),
                    f"focalLength ({focal:g}) and verticalAperture ({aperture:g}) must be positive",
                    field=str(prim.GetPath()),
                )
            fov = math.degrees(2.0 * math.atan(aperture / (2.0 * focal)))
            camera = Camera(
                matrices=np.stack([world(prim, c) for c in codes]),
                times=tuple(float(t) for t in times),
                fov_deg=fov,
            )
        elif prim.HasAPI(UsdLux.LightAPI):
            api = UsdLux.LightAPI(prim)
            intensity = float(api.GetIntensityAttr().Get()) * 2.0 ** float(
                api.GetExposureAttr().Get()
            )
            m = world(prim, Usd.TimeCode.Default())
            if prim.IsA(UsdLux.DistantLight):
                lights.append(Light("distant", tuple(m[2, :3]), intensity))
            elif prim.IsA(UsdLux.SphereLight):
                lights.append(Light("sphere", tuple(m[3, :3]), intensity))
            else:
                ignored.append(str(prim.GetPath()))
    return camera, lights, ignored


def _self_and_ancestors(prim):
    while prim and not prim.IsPseudoRoot():
        yield prim
        prim = prim.GetParent()
