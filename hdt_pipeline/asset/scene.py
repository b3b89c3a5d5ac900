"""The one camera and the one light type of the toolkit, and reading them from USD prims.

Frame: world space, USD's conventions, as the asset and scene files store them.
Matrices are 4x4 in the *row-vector* convention (``p_world = [p, 1] @ M``, the
last row holds the translation), which is what ``Gf.Matrix4d`` holds. A camera
looks along its local -Z with +Y up. A distant light's prim shines along its
local -Z, so its local +Z points from the surface *towards* the light: a
:class:`Light`'s ``vector`` is that direction (towards the light, not along its
travel), exactly as ``--light-dir`` takes it. A sphere light's ``vector`` is its
position.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import MeshError, ParameterError
from ..params import check_choice, check_range

LIGHT_KINDS = ("distant", "sphere")
#: the widest vertical field of view (degrees)
MAX_FOV_DEG = 179.0


def _unit(v, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(v))
    if not np.isfinite(v).all() or n == 0.0:
        raise ParameterError(
            what, f"expected a finite non-zero vector, got {tuple(float(x) for x in v)}"
        )
    return v / n


def look_at(pos, target, up) -> np.ndarray:
    """World matrix (4, 4) float64 (row-vector convention) of a camera at ``pos``
    looking at ``target``.

    Raises
    ------
    ParameterError : pos == target, or up parallel to the view direction.
    """
    pos = np.asarray(pos, dtype=np.float64)
    if np.array_equal(np.asarray(target, dtype=np.float64), pos):
        raise ParameterError("camera_target", f"equals the camera position {tuple(pos.tolist())}")
    z = -_unit(np.asarray(target, dtype=np.float64) - pos, "camera_target")
    up = _unit(up, "camera_up")
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-9:
        raise ParameterError("camera_up", "is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3], m[3, :3] = x, y, z, pos
    return m


def frame_towards(direction) -> np.ndarray:
    """Rotation matrix (4, 4) whose local +Z is ``direction`` (a distant light's prim)."""
    z = _unit(direction, "light direction")
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = x, np.cross(z, x), z
    return m


@dataclasses.dataclass(frozen=True)
class Camera:
    """A perspective pinhole camera, possibly animated.

    Attributes
    ----------
    matrices : (T, 4, 4) float64 local-to-world matrices (row-vector convention),
        one per time sample (T = 1 if static)
    times : tuple of float, the time codes of the samples; empty when static
    vfov : float, vertical field of view in radians, (0, 179 degrees]
    near, far : the clipping range read from a file, or None for a camera made
        in code (the asset writer always frames the mapped mesh instead)
    """

    matrices: np.ndarray
    vfov: float
    times: tuple[float, ...] = ()
    near: float | None = None
    far: float | None = None

    def __post_init__(self) -> None:
        check_range("camera vfov", self.vfov, 0.0, math.radians(MAX_FOV_DEG), lo_open=True)
        m = np.asarray(self.matrices, dtype=np.float64).reshape(-1, 4, 4)
        if self.times and len(self.times) != m.shape[0]:
            raise ParameterError("camera", "one matrix per time sample expected")
        object.__setattr__(self, "matrices", m)

    @property
    def positions(self) -> np.ndarray:
        """(T, 3) float64 camera positions."""
        return self.matrices[:, 3, :3]

    @property
    def position(self) -> np.ndarray:
        """(3,) float64 position of the first sample."""
        return self.matrices[0, 3, :3].copy()

    @property
    def to_camera(self) -> np.ndarray:
        """(4, 4) float64 world-to-camera matrix of the first sample, column-vector
        convention (``p_cam = M @ [p, 1]``), as the rasterizer applies it."""
        return np.linalg.inv(self.matrices[0].T)

    @property
    def fov_deg(self) -> float:
        """The vertical field of view in degrees."""
        return math.degrees(self.vfov)

    @property
    def animated(self) -> bool:
        return len(self.times) > 1


@dataclasses.dataclass(frozen=True)
class Light:
    """A distant light or a sphere (point) light.

    Attributes
    ----------
    kind : "distant" or "sphere"
    vector : (3,) floats. distant: unit direction from the surface *towards* the
        light (normalised here); sphere: world position
    intensity : float >= 0, irradiance at normal incidence (for a sphere light at
        distance 1, falling off as 1/d^2); a file's ``intensity * 2^exposure``
    color : (3,) floats, linear RGB multiplier (default white)
    """

    kind: str
    vector: tuple[float, float, float]
    intensity: float = 1.0
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        check_choice("kind", self.kind, LIGHT_KINDS)
        check_range("intensity", self.intensity, 0.0)
        v = np.asarray(self.vector, dtype=np.float64).reshape(3)
        if self.kind == "distant":
            v = _unit(v, "vector")
        elif not np.isfinite(v).all():
            raise ParameterError(
                "vector", f"expected a finite position, got {tuple(float(x) for x in v)}"
            )
        object.__setattr__(self, "vector", tuple(float(x) for x in v))
        object.__setattr__(self, "color", tuple(float(x) for x in np.reshape(self.color, 3)))

    @property
    def radiance(self) -> np.ndarray:
        """(3,) float64 ``intensity * color``."""
        return self.intensity * np.asarray(self.color, dtype=np.float64)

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


# --------------------------------------------------------------------------- from USD prims
def _world(prim, code, fix: np.ndarray | None) -> np.ndarray:
    from pxr import UsdGeom

    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(code), dtype=np.float64)
    return m if fix is None else m @ fix


def camera_from_prim(file: str, prim, codes, fix: np.ndarray | None = None) -> Camera:
    """The :class:`Camera` of a UsdGeomCamera prim at the time codes ``codes``.

    ``times`` is left empty; ``fix`` (4, 4) row-vector, e.g. a Z-up to Y-up rotation.

    Raises
    ------
    MeshError : not perspective, or focalLength / verticalAperture not positive.
    """
    from pxr import UsdGeom

    cam = UsdGeom.Camera(prim)
    where = str(prim.GetPath())
    if cam.GetProjectionAttr().Get(codes[0]) != UsdGeom.Tokens.perspective:
        raise MeshError(file, "only perspective cameras are supported", field=where)
    focal = float(cam.GetFocalLengthAttr().Get(codes[0]))
    aperture = float(cam.GetVerticalApertureAttr().Get(codes[0]))
    if not (focal > 0.0 and aperture > 0.0):
        raise MeshError(
            file,
            f"focalLength ({focal:g}) and verticalAperture ({aperture:g}) must be positive",
            field=where,
        )
    clip = cam.GetClippingRangeAttr().Get(codes[0])
    return Camera(
        matrices=np.stack([_world(prim, c, fix) for c in codes]),
        vfov=float(2.0 * np.arctan(0.5 * aperture / focal)),
        near=float(clip[0]),
        far=float(clip[1]),
    )


def light_from_prim(prim, code, fix: np.ndarray | None = None) -> Light | None:
    """The :class:`Light` of a UsdLux DistantLight or SphereLight prim (None for other types)."""
    from pxr import UsdLux

    if prim.IsA(UsdLux.DistantLight):
        kind = "distant"
    elif prim.IsA(UsdLux.SphereLight):
        kind = "sphere"
    else:
        return None
    api = UsdLux.LightAPI(prim)
    intensity = api.GetIntensityAttr().Get(code)
    exposure = api.GetExposureAttr().Get(code)
    color = api.GetColorAttr().Get(code)
    m = _world(prim, code, fix)
    return Light(
        kind,
        tuple(m[2, :3]) if kind == "distant" else tuple(m[3, :3]),
        (1.0 if intensity is None else float(intensity))
        * 2.0 ** (0.0 if exposure is None else float(exposure)),
        (1.0, 1.0, 1.0) if color is None else tuple(float(c) for c in color),
    )
