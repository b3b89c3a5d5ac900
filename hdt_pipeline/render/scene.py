"""Read what the renderer needs from an hdt USD asset: mesh, camera, lights, material.

The asset layout is the contract written by ``hdt map`` (``schemas/usd/README.md``):
``/Asset/geo/mesh`` (points, normals, ``primvars:st`` in tile units, tangents and
tangent signs, the per-vertex angle primvars ``primvars:hdt:*``), the material
``/Asset/mtl/hdt`` with its ``hdt:*`` attributes, the camera
``/Asset/scene/camera`` and the lights ``/Asset/scene/light{i}``.

Everything is returned *per triangle corner*: polygons are fan-triangulated and
every attribute, whatever its USD interpolation (constant, uniform, vertex,
varying, faceVarying, indexed or not), is expanded to an array ``(n_tri, 3, ...)``.
Interpolating an attribute at a pixel is then ``sum_k bary[k] * attr[face, k]``.
Geometry (points, normals, tangents, camera, lights) is in world space.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..errors import MeshError
from ..grids import to_vector
from ..mapping.meshio import usd_error

MESH_PATH = "/Asset/geo/mesh"
MATERIAL_PATH = "/Asset/mtl/hdt"
CAMERA_PATH = "/Asset/scene/camera"
SCENE_PATH = "/Asset/scene"
LIGHT_KINDS = ("distant", "sphere")


@dataclasses.dataclass(frozen=True)
class Camera:
    """A perspective pinhole camera.

    Attributes
    ----------
    to_world : (4, 4) float64
        Camera-to-world matrix, column-vector convention (``p_world = M @ [p, 1]``);
        the camera looks along its local -Z with +Y up (USD convention).
    vfov : float
        Vertical field of view, radians (from focalLength / verticalAperture).
    near, far : float
        Clipping range, world units.
    """

    to_world: np.ndarray
    vfov: float
    near: float
    far: float

    @property
    def position(self) -> np.ndarray:
        """(3,) float64 world position."""
        return self.to_world[:3, 3].copy()

    @property
    def to_camera(self) -> np.ndarray:
        """(4, 4) float64 world-to-camera matrix (column-vector convention)."""
        return np.linalg.inv(self.to_world)


@dataclasses.dataclass(frozen=True)
class Light:
    """One light of the scene.

    Attributes
    ----------
    index : int
        ``hdt:lightIndex``: which ``primvars:hdt:*Light{index}`` belong to it.
    kind : "distant" or "sphere"
    vector : (3,) float64
        distant: unit direction *towards* the light (world); sphere: world position.
    radiance : (3,) float64
        ``intensity * color * 2**exposure``: irradiance at normal incidence for a
        distant light, at distance 1 for a sphere light (falls off as 1/d^2).
    """

    index: int
    kind: str
    vector: np.ndarray
    radiance: np.ndarray


@dataclasses.dataclass(frozen=True)
class Material:
    """The ``HdtMaterialAPI`` attributes of ``/Asset/mtl/hdt``.

    ``store`` is resolved against the asset's folder.
    """

    store: Path
    synthesis: str
    tile_size: float
    working_colorspace: str
    light_count: int


@dataclasses.dataclass(frozen=True)
class Scene:
    """A triangulated mesh with its camera, lights and material.

    Attributes (``T`` = number of triangles, ``L`` = number of lights)
    ----------
    path : the asset file
    points : (T, 3, 3) float64 world positions per corner
    normals : (T, 3, 3) float64 world unit normals per corner, or None
    st : (T, 3, 2) float64 texture coordinates in tile units
    tangents : (T, 3, 3) float64 world unit tangents along +s, or None
    signs : (T, 3) float64 tangent handedness (+1 / -1), or None
    view_dirs : (T, 3, 3) float64 unit vector of the view per corner in the local
        frame (from the ``hdt:thetaView`` / ``hdt:phiView`` primvars), or None
    light_dirs : (L, T, 3, 3) float64 the same per light, or None
    light_below : (L, T, 3) float64 1 where the light is below the horizon (the
        ``hdt:belowHorizonLight{i}`` flags, or theta clamped at pi/2 without them), or None
    cull : int
        +1 cull faces wound clockwise as seen (right-handed), -1 the opposite,
        0 double-sided (no culling).
    camera, lights, material
    """

    path: Path
    points: np.ndarray
    normals: np.ndarray | None
    st: np.ndarray
    tangents: np.ndarray | None
    signs: np.ndarray | None
    view_dirs: np.ndarray | None
    light_dirs: np.ndarray | None
    light_below: np.ndarray | None
    cull: int
    camera: Camera
    lights: tuple[Light, ...]
    material: Material

    @property
    def n_triangles(self) -> int:
        return int(self.points.shape[0])


# --------------------------------------------------------------------------- helpers
def _matrix(gf_matrix) -> np.ndarray:
    """A Gf.Matrix4d (row-vector convention) as a column-vector numpy matrix."""
    return np.array(gf_matrix, dtype=np.float64).reshape(4, 4).T


def _transform_points(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p @ m[:3, :3].T + m[:3, 3]


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0.0, n, 1.0)


@dataclasses.dataclass(frozen=True)
class _Topology:
    """Fan triangulation of the polygons, in corner indices.

    ``corners`` (T, 3): face-corner index (into faceVertexIndices) of each triangle corner;
    ``vertex`` (T, 3): point index; ``face`` (T,): polygon of each triangle.
    """

    corners: np.ndarray
    vertex: np.ndarray
    face: np.ndarray
    n_points: int
    n_faces: int
    n_corners: int


def _topology(file: str, counts: np.ndarray, indices: np.ndarray, n_points: int) -> _Topology:
    if counts.size == 0 or np.any(counts < 3) or counts.sum() != indices.size:
        raise MeshError(
            file, "faceVertexCounts/faceVertexIndices do not describe polygons", field=MESH_PATH
        )
    if indices.size and (indices.min() < 0 or indices.max() >= n_points):
        raise MeshError(file, "faceVertexIndices point outside the points array", field=MESH_PATH)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_tri_per_face = counts - 2
    face = np.repeat(np.arange(counts.size), n_tri_per_face)
    k = np.arange(face.size) - np.repeat(np.cumsum(n_tri_per_face) - n_tri_per_face, n_tri_per_face)
    first = starts[face]
    corners = np.stack([first, first + k + 1, first + k + 2], axis=1)
    return _Topology(corners, indices[corners], face, n_points, counts.size, int(indices.size))


def _per_corner(file: str, name: str, values: np.ndarray, interp: str, topo: _Topology):
    """Expand flattened primvar values to (T, 3, ...) following its interpolation."""
    expected = {
        "constant": 1,
        "uniform": topo.n_faces,
        "vertex": topo.n_points,
        "varying": topo.n_points,
        "faceVarying": topo.n_corners,
    }
    if interp not in expected:
        raise MeshError(file, f"unsupported interpolation {interp!r}", field=name)
    if values.shape[0] != expected[interp]:
        raise MeshError(
            file,
            f"{interp} primvar has {values.shape[0]} values, expected {expected[interp]}",
            field=name,
        )
    if interp == "constant":
        return np.broadcast_to(values[0], (*topo.corners.shape, *values.shape[1:])).copy()
    if interp == "uniform":
        return np.repeat(values[topo.face][:, None], 3, axis=1)
    if interp in ("vertex", "varying"):
        return values[topo.vertex]
    return values[topo.corners]


def _primvar(file, api, name, topo, time, required: bool, dims: int | None):
    """Primvar ``name`` per corner as float64, or None when absent and not required."""
    pv = api.GetPrimvar(name)
    if not pv or not pv.HasValue():
        if required:
            raise MeshError(file, "missing primvar", field=f"{MESH_PATH}.primvars:{name}")
        return None
    raw = pv.ComputeFlattened(time)
    if raw is None:
        raise MeshError(file, "primvar has no value at this time", field=f"primvars:{name}")
    values = np.asarray(raw, dtype=np.float64)
    if dims is not None and (
        values.ndim != (1 if dims == 1 else 2) or (dims > 1 and values.shape[1] != dims)
    ):
        raise MeshError(file, f"expected {dims} component(s) per value", field=f"primvars:{name}")
    return _per_corner(file, f"primvars:{name}", values, pv.GetInterpolation(), topo)


#: A vertex theta at least this close to pi/2 marks a clamped (below-horizon) corner.
CLAMPED_THETA = 0.5 * np.pi - 1e-6


def _direction_primvars(file, api, name, topo, time) -> tuple[np.ndarray, np.ndarray]:
    """``hdt:theta{name}`` / ``hdt:phi{name}`` per corner as unit local vectors (T, 3, 3),
    and the below-horizon flags (T, 3) float64 (the primvar, or theta at the clamp)."""
    theta = _primvar(file, api, f"hdt:theta{name}", topo, time, True, 1)
    phi = _primvar(file, api, f"hdt:phi{name}", topo, time, True, 1)
    below = _primvar(file, api, f"hdt:belowHorizon{name}", topo, time, False, 1)
    if below is None:
        below = theta >= CLAMPED_THETA
    return to_vector(theta, phi), (np.asarray(below) > 0).astype(np.float64)


# --------------------------------------------------------------------------- readers
def _open_stage(path: Path):
    from pxr import Tf, Usd

    if not path.is_file():
        raise MeshError(str(path), "asset file not found")
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as exc:
        raise MeshError(str(path), f"cannot open USD asset: {usd_error(exc)}") from None
    if stage is None:
        raise MeshError(str(path), "cannot open USD asset")
    return stage


def _read_camera(file: str, stage, time) -> Camera:
    from pxr import Gf, UsdGeom

    prim = stage.GetPrimAtPath(CAMERA_PATH)
    if not prim or not prim.IsA(UsdGeom.Camera):
        raise MeshError(
            file, "the asset has no camera (run `hdt map` with a camera)", field=CAMERA_PATH
        )
    cam = UsdGeom.Camera(prim).GetCamera(time)
    if cam.projection != Gf.Camera.Perspective:
        raise MeshError(file, "only perspective cameras are supported", field=CAMERA_PATH)
    if cam.focalLength <= 0 or cam.verticalAperture <= 0:
        raise MeshError(
            file, "focalLength and verticalAperture must be positive", field=CAMERA_PATH
        )
    vfov = 2.0 * np.arctan(0.5 * cam.verticalAperture / cam.focalLength)
    near, far = float(cam.clippingRange.min), float(cam.clippingRange.max)
    if not 0.0 < near < far:
        raise MeshError(file, f"bad clippingRange ({near}, {far})", field=CAMERA_PATH)
    return Camera(to_world=_matrix(cam.transform), vfov=float(vfov), near=near, far=far)


def _read_lights(file: str, stage, time) -> tuple[Light, ...]:
    from pxr import UsdGeom, UsdLux

    scene = stage.GetPrimAtPath(SCENE_PATH)
    lights = []
    for prim in scene.GetChildren() if scene else []:
        attr = prim.GetAttribute("hdt:lightIndex")
        if not attr or not attr.HasValue():
            continue
        where = str(prim.GetPath())
        if prim.IsA(UsdLux.DistantLight):
            kind, api = "distant", UsdLux.DistantLight(prim)
        elif prim.IsA(UsdLux.SphereLight):
            kind, api = "sphere", UsdLux.SphereLight(prim)
        else:
            raise MeshError(file, "only DistantLight and SphereLight are supported", field=where)
        m = _matrix(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time))
        if kind == "distant":
            vector = _unit(m[:3, 2])  # light travels along local -Z: towards it is +Z
        else:
            vector = m[:3, 3].copy()
        intensity = api.GetIntensityAttr().Get(time)
        exposure = api.GetExposureAttr().Get(time)
        color = api.GetColorAttr().Get(time)
        radiance = (
            (1.0 if intensity is None else float(intensity))
            * 2.0 ** (0.0 if exposure is None else float(exposure))
            * (np.ones(3) if color is None else np.asarray(color, dtype=np.float64))
        )
        lights.append(Light(int(attr.Get()), kind, vector, radiance))
    if not lights:
        raise MeshError(file, "the asset has no light with hdt:lightIndex", field=SCENE_PATH)
    lights.sort(key=lambda li: li.index)
    seen = [li.index for li in lights]
    if seen != list(range(len(lights))):
        raise MeshError(file, f"hdt:lightIndex values must be 0..L-1, got {seen}", field=SCENE_PATH)
    return tuple(lights)


def _read_material(file: str, path: Path, stage) -> Material:
    prim = stage.GetPrimAtPath(MATERIAL_PATH)
    if not prim:
        raise MeshError(file, "the asset has no hdt material", field=MATERIAL_PATH)

    def get(name, default=None):
        attr = prim.GetAttribute(name)
        value = attr.Get() if attr and attr.HasValue() else None
        if value is None and default is None:
            raise MeshError(file, "missing material attribute", field=f"{MATERIAL_PATH}.{name}")
        return default if value is None else value

    store = get("hdt:store")
    store_rel = getattr(store, "path", store)
    if not store_rel:
        raise MeshError(file, "empty store path", field=f"{MATERIAL_PATH}.hdt:store")
    return Material(
        store=(path.parent / str(store_rel)).resolve(),
        synthesis=str(get("hdt:synthesis", "none")),
        tile_size=float(get("hdt:tileSize", 1.0)),
        working_colorspace=str(get("hdt:workingColorSpace", "")),
        light_count=int(get("hdt:lightCount", 0)),
    )


def read_scene(path: str | Path, time: float | None = None, *, angles: bool = True) -> Scene:
    """Read an asset into a :class:`Scene`.

    Parameters
    ----------
    path : the ``.usda`` / ``.usdc`` / ``.usd`` asset
    time : USD time code; None = the earliest time sample (or the default values)
    angles : read the per-vertex angle primvars (``--angles vertex``); when False
        they are left None and normals and tangents are required instead.

    Raises
    ------
    MeshError : missing file, mesh, camera, light, material or primvar.
    """
    from pxr import Usd, UsdGeom

    path = Path(path)
    file = str(path)
    stage = _open_stage(path)
    tc = Usd.TimeCode.EarliestTime() if time is None else Usd.TimeCode(float(time))
    prim = stage.GetPrimAtPath(MESH_PATH)
    if not prim or not prim.IsA(UsdGeom.Mesh):
        raise MeshError(file, "the asset has no mesh", field=MESH_PATH)
    mesh = UsdGeom.Mesh(prim)
    points = np.asarray(mesh.GetPointsAttr().Get(tc) or [], dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(tc) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(tc) or [], dtype=np.int64)
    topo = _topology(file, counts, indices, points.shape[0])
    to_world = _matrix(mesh.ComputeLocalToWorldTransform(tc))
    linear = to_world[:3, :3]
    normal_matrix = np.linalg.inv(linear).T
    flip = -1 if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded else 1
    cull = 0 if mesh.GetDoubleSidedAttr().Get() else flip * (1 if np.linalg.det(linear) > 0 else -1)

    api = UsdGeom.PrimvarsAPI(prim)
    st = _primvar(file, api, "st", topo, tc, True, 2)
    normals = None
    if mesh.GetNormalsAttr().HasValue():
        raw = np.asarray(mesh.GetNormalsAttr().Get(tc), dtype=np.float64).reshape(-1, 3)
        normals = _per_corner(file, "normals", raw, mesh.GetNormalsInterpolation(), topo)
        normals = _unit(normals @ normal_matrix.T)
    tangents = _primvar(file, api, "tangents", topo, tc, not angles, 3)
    signs = _primvar(file, api, "tangentSigns", topo, tc, not angles, 1)
    if tangents is not None:
        tangents = _unit(tangents @ linear.T)
    if not angles and normals is None:
        raise MeshError(file, "--angles pixel needs mesh normals", field=f"{MESH_PATH}.normals")

    camera = _read_camera(file, stage, tc)
    lights = _read_lights(file, stage, tc)
    material = _read_material(file, path, stage)
    view_dirs = light_dirs = light_below = None
    if angles:
        view_dirs = _direction_primvars(file, api, "View", topo, tc)[0]
        per_light = [_direction_primvars(file, api, f"Light{li.index}", topo, tc) for li in lights]
        light_dirs = np.stack([d for d, _ in per_light])
        light_below = np.stack([b for _, b in per_light])
    return Scene(
        path=path,
        points=_transform_points(to_world, points)[topo.vertex],
        normals=normals,
        st=st,
        tangents=tangents,
        signs=None if signs is None else np.where(signs < 0, -1.0, 1.0),
        view_dirs=view_dirs,
        light_dirs=light_dirs,
        light_below=light_below,
        cull=int(cull),
        camera=camera,
        lights=lights,
        material=material,
    )
