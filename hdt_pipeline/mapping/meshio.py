"""Mesh files (OBJ, PLY, STL, OFF through pymeshlab; USD through pxr) read into arrays.

Every reader returns a :class:`MeshData`: a triangle mesh (polygons are
fan-triangulated) with optional per-corner ("wedge") texture coordinates in
the USD convention, st (0, 0) = the bottom-left of the image (OBJ's ``vt``
uses the same convention). Points are in the file's units, Y up.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..asset.contract import NAMESPACE
from ..asset.reader import usd_error
from ..errors import MeshError, ParameterError

MESHLAB_SUFFIXES = (".obj", ".ply", ".stl", ".off")
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


@dataclasses.dataclass(frozen=True)
class MeshData:
    """A triangle mesh as plain arrays.

    Attributes
    ----------
    points : (V, 3) float64
    faces : (F, 3) int64, counter-clockwise seen from outside (right-handed)
    corner_uv : (F * 3, 2) float64 or None
        Texture coordinates of each face corner (row ``3 f + k`` = corner k of face f).
    meters_per_unit : float
        Scale of the units (1.0 when the file does not say).
    """

    points: np.ndarray
    faces: np.ndarray
    corner_uv: np.ndarray | None
    meters_per_unit: float = 1.0

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])


def triangulate(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Fan-triangulate polygons.

    Parameters
    ----------
    counts : (P,) int, corners of each polygon (polygons with < 3 corners are dropped)
    indices : (sum(counts),) int, anything indexed per polygon corner

    Returns
    -------
    (T, 3) int64 : positions into ``indices`` (corner numbers) of each triangle's corners.
    """
    counts = np.asarray(counts, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    n_tri = np.maximum(counts - 2, 0)
    poly = np.repeat(np.arange(counts.size), n_tri)
    k = np.arange(n_tri.sum()) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    base = starts[poly]
    return np.stack([base, base + k + 1, base + k + 2], axis=1)


def read_mesh(
    path: str | Path, patterns: tuple[str, ...] = (), material: str | None = None
) -> MeshData:
    """Read a mesh file into a :class:`MeshData`.

    ``patterns`` / ``material`` choose the meshes of a USD file
    (:func:`~.targets.select_targets`); every mesh by default.

    Raises
    ------
    MeshError : missing, unreadable, unsupported format, or no faces.
    ParameterError : ``patterns`` or ``material`` for a file that is not USD.
    """
    path = Path(path)
    if not path.is_file():
        raise MeshError(str(path), "mesh file not found")
    if path.stat().st_size == 0:
        raise MeshError(str(path), "mesh file is empty")
    suffix = path.suffix.lower()
    if suffix in MESHLAB_SUFFIXES:
        if patterns or material:
            raise ParameterError("prims" if patterns else "material", "needs a USD input")
        mesh = _read_meshlab(path)
    elif suffix in USD_SUFFIXES:
        mesh = _read_usd(path, patterns, material)
    else:
        allowed = ", ".join(MESHLAB_SUFFIXES + USD_SUFFIXES)
        raise MeshError(str(path), f"unsupported mesh format {suffix!r}; expected one of {allowed}")
    if mesh.n_faces == 0:
        raise MeshError(str(path), "mesh has no faces")
    if not np.isfinite(mesh.points).all():
        raise MeshError(str(path), "mesh has non-finite vertex positions", field="points")
    return mesh


def _read_meshlab(path: Path) -> MeshData:
    import pymeshlab

    ms = pymeshlab.MeshSet()
    try:
        ms.load_new_mesh(str(path))
    except pymeshlab.PyMeshLabException as exc:
        detail = " ".join(str(exc).split()).replace(str(path), path.name)
        raise MeshError(str(path), f"cannot read mesh: {detail}") from None
    m = ms.current_mesh()
    faces = np.asarray(m.face_matrix(), dtype=np.int64).reshape(-1, 3)
    uv = None
    if m.has_wedge_tex_coord() and faces.shape[0]:
        uv = np.asarray(m.wedge_tex_coord_matrix(), dtype=np.float64).reshape(-1, 2)
    elif m.has_vertex_tex_coord() and faces.shape[0]:
        uv = np.asarray(m.vertex_tex_coord_matrix(), dtype=np.float64)[faces.ravel()]
    points = np.asarray(m.vertex_matrix(), dtype=np.float64).reshape(-1, 3)
    return MeshData(points=points, faces=faces, corner_uv=uv)


def open_usd(path: Path):
    """The composed stage of a USD file, or a MeshError naming it."""
    from pxr import Usd

    try:
        return Usd.Stage.Open(str(path))
    except Exception as exc:  # pxr raises Tf.ErrorException for unreadable layers
        raise MeshError(str(path), f"cannot open USD stage: {usd_error(exc)}") from None


def _read_usd(path: Path, patterns: tuple[str, ...], material: str | None) -> MeshData:
    """The targeted UsdGeomMeshes of the stage, in world space (Y up), merged into one mesh."""
    from pxr import Gf, Usd, UsdGeom

    from .targets import select_targets

    stage = open_usd(path)
    to_y_up = up_axis_matrix(stage)
    all_points, all_faces, all_uv = [], [], []
    offset = 0
    any_uv = True
    for target in select_targets(str(path), stage, patterns, material):
        prim = stage.GetPrimAtPath(target.path)
        mesh = UsdGeom.Mesh(prim)
        pts = mesh.GetPointsAttr().Get()
        counts = mesh.GetFaceVertexCountsAttr().Get()
        idx = mesh.GetFaceVertexIndicesAttr().Get()
        if pts is None or counts is None or idx is None or len(pts) == 0:
            continue
        xf = np.array(mesh.ComputeLocalToWorldTransform(Usd.TimeCode.Default()) * Gf.Matrix4d(1))
        xf = xf @ to_y_up
        p = np.asarray(pts, dtype=np.float64)
        p = p @ xf[:3, :3] + xf[3, :3]
        counts = np.asarray(counts, dtype=np.int64)
        idx = np.asarray(idx, dtype=np.int64)
        if counts.sum() != idx.size or (idx.size and (idx.min() < 0 or idx.max() >= len(p))):
            raise MeshError(
                str(path), "face indices do not match the points", field=str(prim.GetPath())
            )
        tri = triangulate(counts, idx)
        if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
            tri = tri[:, ::-1]
        if np.linalg.det(xf[:3, :3]) < 0:
            tri = tri[:, ::-1]
        uv = corner_st(mesh, counts, idx)
        if uv is None:
            any_uv = False
        else:
            all_uv.append(uv[tri.ravel()])
        all_points.append(p)
        all_faces.append(idx[tri] + offset)
        offset += len(p)
    if not all_points:
        return MeshData(np.zeros((0, 3)), np.zeros((0, 3), np.int64), None)
    return MeshData(
        points=np.concatenate(all_points),
        faces=np.concatenate(all_faces),
        corner_uv=np.concatenate(all_uv) if any_uv else None,
        meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)),
    )


def corner_values(values, interp: str, counts: np.ndarray, idx: np.ndarray) -> np.ndarray | None:
    """Flattened primvar ``values`` per polygon corner (rows ``len(idx)``), or None when its
    interpolation and length do not fit the topology."""
    from pxr import UsdGeom

    if values is None:
        return None
    values = np.asarray(values, dtype=np.float64)
    values = values.reshape(values.shape[0], -1)
    if interp == UsdGeom.Tokens.faceVarying and len(values) == idx.size:
        return values
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying) and len(values) > idx.max():
        return values[idx]
    if interp == UsdGeom.Tokens.uniform and len(values) == counts.size:
        return np.repeat(values, counts, axis=0)
    if interp == UsdGeom.Tokens.constant and len(values) == 1:
        return np.repeat(values, idx.size, axis=0)
    return None


def corner_st(mesh, counts: np.ndarray, idx: np.ndarray, time=None) -> np.ndarray | None:
    """The mesh's ``st`` (or first texCoord2f primvar) per polygon corner, or None."""
    from pxr import Sdf, Usd, UsdGeom

    time = Usd.TimeCode.Default() if time is None else time
    api = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    candidates = [api.GetPrimvar("st")] + [
        pv for pv in api.GetPrimvars() if pv.GetTypeName() == Sdf.ValueTypeNames.TexCoord2fArray
    ]
    for pv in candidates:
        if not pv or not pv.HasValue() or pv.GetPrimvarName().startswith(NAMESPACE):
            continue
        st = corner_values(pv.ComputeFlattened(time), pv.GetInterpolation(), counts, idx)
        if st is not None and st.shape[1] == 2:
            return st
    return None


def up_axis_matrix(stage) -> np.ndarray:
    """4x4 (row-vector convention) taking the stage's up axis to +Y: identity for Y up."""
    from pxr import UsdGeom

    m = np.eye(4)
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:
        # rotate -90 deg about X: (x, y, z) -> (x, z, -y)
        m[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    return m
