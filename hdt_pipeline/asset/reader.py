"""Read an hdt USD asset into its :class:`~.description.Scene`: the one asset reader.

``hdt bake`` and ``hdt render`` both read an asset through :func:`read_asset`.
The layout and names are the contract of :mod:`.contract` (``schemas/usd/README.md``):
the mapped meshes (points, normals, ``primvars:hdt:st`` in tile units, tangents
and tangent signs, the angle primvars), the material with its ``HdtMaterialAPI``
attributes, the camera and the lights (each with its ``hdt:lightIndex``). The
stage is composed, so a flattened asset and an override layer over a user's
asset (its meshes wherever they are, under their own transforms) read alike.

Polygons are fan-triangulated and every attribute, whatever its USD
interpolation (constant, uniform, vertex, varying, faceVarying, indexed or not),
is expanded to an array ``(n_tri, 3, ...)``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..errors import MeshError
from ..grids import vector_of_trig
from . import contract as C
from .description import Material, Scene
from .prefetch import prefetched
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


def _topology(
    file: str, counts: np.ndarray, indices: np.ndarray, n_points: int, where: str = C.MESH
) -> _Topology:
    if counts.size == 0 or np.any(counts < 3) or counts.sum() != indices.size:
        raise MeshError(
            file, "faceVertexCounts/faceVertexIndices do not describe polygons", field=where
        )
    if indices.size and (indices.min() < 0 or indices.max() >= n_points):
        raise MeshError(file, "faceVertexIndices point outside the points array", field=where)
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


def _primvar_values(file, api, name, time, required: bool, dims: int | None):
    """Primvar ``name``'s flattened values as float64 and its interpolation, or None when
    absent and not required (:func:`_per_corner` spreads them to the corners)."""
    pv = api.GetPrimvar(name)
    if not pv or not pv.HasValue():
        if required:
            where = str(api.GetPrim().GetPath())
            raise MeshError(file, "missing primvar", field=f"{where}.primvars:{name}")
        return None
    raw = pv.ComputeFlattened(time)
    if raw is None:
        raise MeshError(file, "primvar has no value at this time", field=f"primvars:{name}")
    values = np.asarray(raw, dtype=np.float64)
    if dims is not None and (
        values.ndim != (1 if dims == 1 else 2) or (dims > 1 and values.shape[1] != dims)
    ):
        raise MeshError(file, f"expected {dims} component(s) per value", field=f"primvars:{name}")
    return values, pv.GetInterpolation()


def _primvar(file, api, name, topo, time, required: bool, dims: int | None):
    """Primvar ``name`` per corner as float64, or None when absent and not required."""
    got = _primvar_values(file, api, name, time, required, dims)
    return None if got is None else _per_corner(file, f"primvars:{name}", *got, topo)


#: A vertex theta at least this close to pi/2 marks a clamped (below-horizon) corner.
CLAMPED_THETA = 0.5 * np.pi - 1e-6


def _direction_primvars(file, api, name, topo, time) -> tuple[np.ndarray, np.ndarray]:
    """The angle primvars of direction ``name`` per corner as unit local vectors (T, 3, 3),
    and the below-horizon flags (T, 3) float64 (the primvar, or theta at the clamp).

    The sines and cosines are taken of the primvars' values, then spread to the corners
    (a value serves several corners)."""
    theta, theta_interp = _primvar_values(file, api, C.theta(name), time, True, 1)
    phi, phi_interp = _primvar_values(file, api, C.phi(name), time, True, 1)

    def spread(values, interp, what):
        return _per_corner(file, f"primvars:{what}", values, interp, topo)

    below = _primvar(file, api, C.below_horizon(name), topo, time, False, 1)
    if below is None:
        below = spread(theta >= CLAMPED_THETA, theta_interp, C.theta(name))
    vectors = vector_of_trig(
        spread(np.sin(theta), theta_interp, C.theta(name)),
        spread(np.cos(theta), theta_interp, C.theta(name)),
        spread(np.cos(phi), phi_interp, C.phi(name)),
        spread(np.sin(phi), phi_interp, C.phi(name)),
    )
    return vectors, (np.asarray(below) > 0).astype(np.float64)


# --------------------------------------------------------------------------- readers
def _open_stage(path: Path):
    from pxr import Tf, Usd

    ahead = prefetched(path)  # a stage opened ahead (:mod:`.prefetch`) holds the layers
    if not path.is_file():
        raise MeshError(str(path), "asset file not found")
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as exc:
        raise MeshError(str(path), f"cannot open USD asset: {usd_error(exc)}") from None
    del ahead  # the stage holds them now
    if stage is None:
        raise MeshError(str(path), "cannot open USD asset")
    return stage


def _find_material(file: str, stage):
    """The one material carrying ``hdt:store`` (None when there is none)."""
    from pxr import UsdShade

    found = [
        prim
        for prim in stage.Traverse()
        if prim.IsA(UsdShade.Material) and prim.GetAttribute(C.STORE).HasAuthoredValue()
    ]
    if len(found) > 1:
        paths = ", ".join(str(p.GetPath()) for p in found)
        raise MeshError(file, f"more than one hdt material ({paths})", field=C.STORE)
    return found[0] if found else None


def _read_camera(file: str, stage, time, root: str) -> Camera:
    from pxr import UsdGeom

    where = C.camera_path(root)
    prim = stage.GetPrimAtPath(where)
    if not prim or not prim.IsA(UsdGeom.Camera):
        raise MeshError(file, "the asset has no camera (run `hdt map` with a camera)", field=where)
    camera = camera_from_prim(file, prim, [time])
    if not 0.0 < camera.near < camera.far:
        raise MeshError(file, f"bad clippingRange ({camera.near}, {camera.far})", field=where)
    return camera


def _read_lights(file: str, stage, time, root: str) -> tuple[Light, ...]:
    where = f"{root}/scene"
    scene = stage.GetPrimAtPath(where)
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
        raise MeshError(file, f"the asset has no light with {C.LIGHT_INDEX}", field=where)
    indexed.sort(key=lambda il: il[0])
    seen = [i for i, _ in indexed]
    if seen != list(range(len(indexed))):
        raise MeshError(file, f"{C.LIGHT_INDEX} values must be 0..L-1, got {seen}", field=where)
    return tuple(light for _, light in indexed)


def _store_path(attr, relative: str, path: Path) -> Path:
    """The store's absolute path: ``relative`` anchored at the folder of the layer that
    authored the value (an override layer may sit in another folder than the asset it
    layers over), as USD anchors asset paths; the root layer's folder for an anonymous
    layer. Old assets whose ``hdt:store`` is a plain string resolve the same way."""
    anchor = path.parent
    for spec in attr.GetPropertyStack():
        if spec.HasDefaultValue():
            if spec.layer.realPath:
                anchor = Path(spec.layer.realPath).parent
            break
    return (anchor / relative).resolve()


def _read_material(file: str, path: Path, prim) -> Material:
    where = str(prim.GetPath())

    def get(name, default=None):
        attr = prim.GetAttribute(name)
        value = attr.Get() if attr and attr.HasValue() else None
        if value is None and default is None:
            raise MeshError(file, "missing material attribute", field=f"{where}.{name}")
        return default if value is None else value

    store = get(C.STORE)
    store_rel = getattr(store, "path", store)
    if not store_rel:
        raise MeshError(file, "empty store path", field=f"{where}.{C.STORE}")
    return Material(
        store=_store_path(prim.GetAttribute(C.STORE), str(store_rel), path),
        synthesis=str(get(C.SYNTHESIS, "none")),
        tile_size=float(get(C.TILE_SIZE, 1.0)),
        working_colorspace=str(get(C.WORKING_COLORSPACE, "")),
        light_count=int(get(C.LIGHT_COUNT, 0)),
    )


def _bound_faces(prim, material: str, n_faces: int) -> np.ndarray:
    """(F,) bool: the faces of a mesh whose resolved binding is ``material`` (its own
    binding, or the binding of the GeomSubsets of the materialBind family)."""
    from pxr import UsdShade

    def bound(p) -> bool:
        mat = UsdShade.MaterialBindingAPI(p).ComputeBoundMaterial()[0]
        return bool(mat) and str(mat.GetPath()) == material

    mask = np.full(n_faces, bound(prim))
    for subset in UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets():
        faces = np.asarray(subset.GetIndicesAttr().Get() or [], dtype=np.int64)
        mask[faces[(faces >= 0) & (faces < n_faces)]] = bound(subset.GetPrim())
    return mask


def _frames(file, mesh, api, topo, tc, linear: np.ndarray, det_sign: float) -> dict:
    """A mesh's world unit normals and tangents (T, 3, 3) and tangent signs (T, 3) per
    corner (``--angles pixel``); MeshError when any is missing."""
    where = str(mesh.GetPrim().GetPath())
    normals = api.GetPrimvar("normals")
    if normals and normals.HasValue():
        raw = np.asarray(normals.ComputeFlattened(tc), dtype=np.float64).reshape(-1, 3)
        interp = normals.GetInterpolation()
    elif mesh.GetNormalsAttr().HasValue():
        raw = np.asarray(mesh.GetNormalsAttr().Get(tc), dtype=np.float64).reshape(-1, 3)
        interp = mesh.GetNormalsInterpolation()
    else:
        raise MeshError(file, "--angles pixel needs mesh normals", field=f"{where}.normals")
    per = _per_corner(file, f"{where}.normals", raw, interp, topo)
    tangents = _primvar(file, api, C.TANGENTS, topo, tc, True, 3)
    signs = _primvar(file, api, C.TANGENT_SIGNS, topo, tc, True, 1)
    return {
        "normals": _unit(per @ np.linalg.inv(linear)),
        "tangents": _unit(tangents @ linear.T),
        "signs": np.where(signs * det_sign < 0, -1.0, 1.0),
    }


#: the per-corner arrays of one mesh, in the order :class:`Scene` takes them
_CORNER_FIELDS = ("points", "normals", "st", "tangents", "signs", "view_dirs")


def _read_mesh(file, prim, tc, angles: bool, n_lights: int, material: str) -> dict | None:
    """One mapped mesh's triangles bound to ``material``, per corner, world space, wound so
    that front faces are counter-clockwise seen from outside; None when none is bound."""
    from pxr import UsdGeom

    where = str(prim.GetPath())
    mesh = UsdGeom.Mesh(prim)
    points = np.asarray(mesh.GetPointsAttr().Get(tc) or [], dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(tc) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(tc) or [], dtype=np.int64)
    topo = _topology(file, counts, indices, points.shape[0], where)
    keep = _bound_faces(prim, material, topo.n_faces)[topo.face]
    if not keep.any():
        return None
    to_world = _matrix(mesh.ComputeLocalToWorldTransform(tc))
    linear = to_world[:3, :3]
    det_sign = 1.0 if np.linalg.det(linear) > 0 else -1.0
    flip = -1 if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded else 1

    api = UsdGeom.PrimvarsAPI(prim)
    out = {"st": _primvar(file, api, C.ST, topo, tc, True, 2)}
    out["normals"] = out["tangents"] = out["signs"] = None
    if not angles:  # the local frames: what the angles are computed from
        out.update(_frames(file, mesh, api, topo, tc, linear, det_sign))
    out["points"] = _transform_points(to_world, points)[topo.vertex]
    out["view_dirs"] = out["light_dirs"] = out["light_below"] = None
    if angles:
        out["view_dirs"] = _direction_primvars(file, api, C.VIEW, topo, tc)[0]
        per_light = [
            _direction_primvars(file, api, C.light_direction(i), topo, tc) for i in range(n_lights)
        ]
        out["light_dirs"] = np.stack([d for d, _ in per_light])
        out["light_below"] = np.stack([b for _, b in per_light])
    reverse, every = flip * det_sign < 0, bool(keep.all())
    for name in (*_CORNER_FIELDS, "light_dirs", "light_below"):
        value = out[name]
        if value is None or (every and not reverse):
            continue
        if not every:
            value = value[:, keep] if name.startswith("light_") else value[keep]
        if reverse:
            value = value[:, :, ::-1] if name.startswith("light_") else value[:, ::-1]
        out[name] = value
    out["double_sided"] = bool(mesh.GetDoubleSidedAttr().Get())
    return out


def read_asset(path: str | Path, time: float | None = None, *, angles: bool = True) -> Scene:
    """Read an asset (composed: an override layer reads through to the asset it sublayers)
    into a :class:`Scene`.

    The hdt material is the one material with ``hdt:store``; its owned root
    (``{root}/mtl/hdt``) holds the camera and lights (``{root}/scene``). The
    mesh is every UsdGeomMesh with ``primvars:hdt:st``, restricted to the faces
    bound to that material, concatenated; each mesh's triangles are re-wound so
    that front faces are counter-clockwise (``cull`` +1), or ``cull`` is 0 when
    any of them is double-sided. Tangent signs are turned from each mesh's
    space into the world's (times the sign of its transform's determinant).

    Parameters
    ----------
    path : the ``.usda`` / ``.usdc`` / ``.usd`` asset
    time : USD time code; None = the earliest time sample (or the default values)
    angles : read the per-vertex angle primvars (``--angles vertex``), leaving the
        normals, tangents and signs None (only ``--angles pixel`` needs them); when
        False the angles are left None and normals and tangents are required instead.

    Raises
    ------
    MeshError : missing file, mesh, camera, light, material or primvar.
    """
    from pxr import Usd, UsdGeom

    path = Path(path)
    file = str(path)
    stage = _open_stage(path)
    tc = Usd.TimeCode.EarliestTime() if time is None else Usd.TimeCode(float(time))
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    if not meshes:
        raise MeshError(file, "not an hdt asset: no mesh", field=C.MESH)
    mat_prim = _find_material(file, stage)
    root = C.owned_root(str(mat_prim.GetPath())) if mat_prim else C.ROOT
    camera = _read_camera(file, stage, tc, root)
    lights = _read_lights(file, stage, tc, root)
    if mat_prim is None:
        raise MeshError(file, "the asset has no hdt material", field=C.MATERIAL)
    material = _read_material(file, path, mat_prim)
    if material.light_count != len(lights):
        raise MeshError(
            file,
            f"{C.LIGHT_COUNT} is {material.light_count} but the scene has {len(lights)} light(s)",
            field=f"{mat_prim.GetPath()}.{C.LIGHT_COUNT}",
        )
    mapped = [p for p in meshes if UsdGeom.PrimvarsAPI(p).HasPrimvar(C.ST)]
    parts = [
        part
        for p in mapped
        if (part := _read_mesh(file, p, tc, angles, len(lights), str(mat_prim.GetPath())))
    ]
    if not parts:
        raise MeshError(
            file, f"no mesh with primvars:{C.ST} is bound to the hdt material", field=C.MESH
        )

    def cat(name, axis=0):
        values = [p[name] for p in parts]
        if any(v is None for v in values):
            return None
        return values[0] if len(values) == 1 else np.concatenate(values, axis=axis)

    return Scene(
        path=path,
        points=cat("points"),
        normals=cat("normals"),
        st=cat("st"),
        tangents=cat("tangents"),
        signs=cat("signs"),
        view_dirs=cat("view_dirs"),
        light_dirs=cat("light_dirs", 1),
        light_below=cat("light_below", 1),
        cull=0 if any(p["double_sided"] for p in parts) else 1,
        camera=camera,
        lights=lights,
        material=material,
    )
