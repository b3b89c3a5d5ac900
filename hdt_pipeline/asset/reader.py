"""Read an hdt USD asset into its :class:`~.description.Scene`: the one asset reader.

``hdt bake`` and ``hdt render`` both read an asset through :func:`read_asset`.
The layout and names are the contract of :mod:`.contract` (``schemas/usd/README.md``):
the mesh (points, normals, ``primvars:st`` in tile units, tangents and tangent
signs, the angle primvars), the material with its ``HdtMaterialAPI`` attributes,
the camera and the lights (each with its ``hdt:lightIndex``).

Polygons are fan-triangulated and every attribute, whatever its USD
interpolation (constant, uniform, vertex, varying, faceVarying, indexed or not),
is expanded to an array ``(n_tri, 3, ...)``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..errors import MeshError
from ..grids import to_vector
from . import contract as C
from .description import Material, Scene
from .scene import Camera, Light, camera_from_prim, light_from_prim


def usd_error(exc: Exception) -> str:
    """The last line of a pxr error (its text spans several lines), for a one-line message."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[-1] if lines else "unreadable"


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
            file, "faceVertexCounts/faceVertexIndices do not describe polygons", field=C.MESH
        )
    if indices.size and (indices.min() < 0 or indices.max() >= n_points):
        raise MeshError(file, "faceVertexIndices point outside the points array", field=C.MESH)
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
            raise MeshError(file, "missing primvar", field=f"{C.MESH}.primvars:{name}")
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
    """The angle primvars of direction ``name`` per corner as unit local vectors (T, 3, 3),
    and the below-horizon flags (T, 3) float64 (the primvar, or theta at the clamp)."""
    theta = _primvar(file, api, C.theta(name), topo, time, True, 1)
    phi = _primvar(file, api, C.phi(name), topo, time, True, 1)
    below = _primvar(file, api, C.below_horizon(name), topo, time, False, 1)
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
    from pxr import UsdGeom

    prim = stage.GetPrimAtPath(C.CAMERA)
    if not prim or not prim.IsA(UsdGeom.Camera):
        raise MeshError(
            file, "the asset has no camera (run `hdt map` with a camera)", field=C.CAMERA
        )
    camera = camera_from_prim(file, prim, [time])
    if not 0.0 < camera.near < camera.far:
        raise MeshError(file, f"bad clippingRange ({camera.near}, {camera.far})", field=C.CAMERA)
    return camera


def _read_lights(file: str, stage, time) -> tuple[Light, ...]:
    scene = stage.GetPrimAtPath(C.SCENE)
    indexed: list[tuple[int, Light]] = []
    for prim in scene.GetChildren() if scene else []:
        attr = prim.GetAttribute(C.LIGHT_INDEX)
        if not attr or not attr.HasValue():
            continue
        light = light_from_prim(prim, time)
        if light is None:
            raise MeshError(
                file, "only DistantLight and SphereLight are supported", field=str(prim.GetPath())
            )
        indexed.append((int(attr.Get()), light))
    if not indexed:
        raise MeshError(file, f"the asset has no light with {C.LIGHT_INDEX}", field=C.SCENE)
    indexed.sort(key=lambda il: il[0])
    seen = [i for i, _ in indexed]
    if seen != list(range(len(indexed))):
        raise MeshError(file, f"{C.LIGHT_INDEX} values must be 0..L-1, got {seen}", field=C.SCENE)
    return tuple(light for _, light in indexed)


def _read_material(file: str, path: Path, stage) -> Material:
    prim = stage.GetPrimAtPath(C.MATERIAL)
    if not prim:
        raise MeshError(file, "the asset has no hdt material", field=C.MATERIAL)

    def get(name, default=None):
        attr = prim.GetAttribute(name)
        value = attr.Get() if attr and attr.HasValue() else None
        if value is None and default is None:
            raise MeshError(file, "missing material attribute", field=f"{C.MATERIAL}.{name}")
        return default if value is None else value

    store = get(C.STORE)
    store_rel = getattr(store, "path", store)
    if not store_rel:
        raise MeshError(file, "empty store path", field=f"{C.MATERIAL}.{C.STORE}")
    return Material(
        store=(path.parent / str(store_rel)).resolve(),
        synthesis=str(get(C.SYNTHESIS, "none")),
        tile_size=float(get(C.TILE_SIZE, 1.0)),
        working_colorspace=str(get(C.WORKING_COLORSPACE, "")),
        light_count=int(get(C.LIGHT_COUNT, 0)),
    )


def read_asset(path: str | Path, time: float | None = None, *, angles: bool = True) -> Scene:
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
    prim = stage.GetPrimAtPath(C.MESH)
    if not prim or not prim.IsA(UsdGeom.Mesh):
        raise MeshError(file, "not an hdt asset: no mesh", field=C.MESH)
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
    st = _primvar(file, api, C.ST, topo, tc, True, 2)
    normals = None
    if mesh.GetNormalsAttr().HasValue():
        raw = np.asarray(mesh.GetNormalsAttr().Get(tc), dtype=np.float64).reshape(-1, 3)
        normals = _per_corner(file, "normals", raw, mesh.GetNormalsInterpolation(), topo)
        normals = _unit(normals @ normal_matrix.T)
    tangents = _primvar(file, api, C.TANGENTS, topo, tc, not angles, 3)
    signs = _primvar(file, api, C.TANGENT_SIGNS, topo, tc, not angles, 1)
    if tangents is not None:
        tangents = _unit(tangents @ linear.T)
    if not angles and normals is None:
        raise MeshError(file, "--angles pixel needs mesh normals", field=f"{C.MESH}.normals")

    camera = _read_camera(file, stage, tc)
    lights = _read_lights(file, stage, tc)
    material = _read_material(file, path, stage)
    if material.light_count != len(lights):
        raise MeshError(
            file,
            f"{C.LIGHT_COUNT} is {material.light_count} but the scene has {len(lights)} light(s)",
            field=f"{C.MATERIAL}.{C.LIGHT_COUNT}",
        )
    view_dirs = light_dirs = light_below = None
    if angles:
        view_dirs = _direction_primvars(file, api, C.VIEW, topo, tc)[0]
        per_light = [
            _direction_primvars(file, api, C.light_direction(i), topo, tc)
            for i in range(len(lights))
        ]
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
