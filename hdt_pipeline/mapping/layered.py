"""``map_layered``: a USD asset mapped the way USD pipelines work, as a layer over it.

The written layer sublayers the user's asset and adds only what we own
(:func:`hdt_pipeline.asset.writer.write_override_layer`): on each targeted mesh
(:mod:`.targets`), ``over`` opinions with our primvars on its *authored* faces
(quads stay quads), our material and its binding, and the camera and lights.
Geometry, names, hierarchy, other materials, up axis and units stay as authored.

How our per-wedge data lands on the authored faces: every polygon is
fan-triangulated only to compute (the triangles are never written); a *wedge*
is an authored face corner's (vertex, texture coordinate, authored normal);
every primvar we write is faceVarying, indexed by the wedge of each authored
face corner. Texture coordinates are the mesh's own (``st`` or its first
texCoord2f primvar) in tile units (``primvars:hdt:st``); a mesh without any
is unwrapped by xatlas on its triangles, and a polygon whose triangles xatlas
puts in different charts is an error (it cannot keep one coordinate per corner).

Frames: every mesh is computed in world space (its ``ComputeLocalToWorldTransform``
at each time code), normals turned by the inverse transpose (authored ones)
or made from world triangles wound outwards (the winding flips when the
orientation is leftHanded or the transform's determinant is negative), so
non-uniform scale and mirroring give the right angles. Tangents are then
written back in the mesh's own space (``t_world @ inv(L)``, normalised) and
their signs multiplied by the sign of the determinant; the reader undoes both.

Time: the angle primvars get one sample per time code where the mesh's points,
its transform (or an ancestor's) or the camera has a sample; tangents get
samples only when the mesh itself moves.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from ..asset import (
    Camera,
    DirectionAngles,
    Material,
    corner_scene,
    relative_asset_path,
)
from ..asset import contract as C
from ..asset.writer import MeshOverride, write_override_layer
from ..errors import MeshError, ParameterError
from ..lookup.local_frame import unit
from ..progress import ProgressFn, report
from ..store import open_source
from ..tiles import source_map
from .angles import surface_angles
from .bake import bake_texture
from .meshio import corner_st, corner_values, open_usd, triangulate, up_axis_matrix
from .params import DEFAULT_TILES_ACROSS, MapParams, params_summary
from .scene import Frame, resolve_scene, transform_times
from .tangents import tangent_frames, vertex_normals
from .targets import Target, select_targets, split_list
from .texture import material_info, write_texture
from .unwrap import unwrap, world_per_uv


@dataclasses.dataclass
class _Mesh:
    """One target as authored, and what is computed for it.

    counts (F,), indices (C,) int64; tri (T, 3): authored corner numbers of each fan
    triangle, wound outwards in world space; corner_uv (C, 2) or None (before unwrap);
    times: the time codes of its points' and transforms' samples; moving: any of them.
    """

    file: str
    target: Target
    prim: object
    counts: np.ndarray
    indices: np.ndarray
    tri: np.ndarray
    corner_uv: np.ndarray | None
    times: tuple[float, ...]
    moving: bool
    unwrapped: bool = False


def _world(prim, code) -> np.ndarray:
    from pxr import UsdGeom

    return np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(code), dtype=np.float64)


def _points(mesh, code) -> np.ndarray:
    from pxr import UsdGeom

    pts = UsdGeom.Mesh(mesh.prim).GetPointsAttr().Get(code)
    points = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
    if not np.isfinite(points).all():
        raise MeshError(mesh.file, "mesh has non-finite vertex positions", field=mesh.target.path)
    return points


def _world_points(mesh: _Mesh, code) -> tuple[np.ndarray, np.ndarray]:
    """World points (V, 3) and the 4x4 row-vector local-to-world matrix at ``code``."""
    m = _world(mesh.prim, code)
    return _points(mesh, code) @ m[:3, :3] + m[3, :3], m


def _corner_normals(mesh: _Mesh, code, m: np.ndarray) -> np.ndarray | None:
    """Authored normals (``primvars:normals``, else ``normals``) per corner, world, unit."""
    from pxr import UsdGeom

    geom = UsdGeom.Mesh(mesh.prim)
    pv = UsdGeom.PrimvarsAPI(mesh.prim).GetPrimvar("normals")
    if pv and pv.HasValue():
        values, interp = pv.ComputeFlattened(code), pv.GetInterpolation()
    elif geom.GetNormalsAttr().HasValue():
        values, interp = geom.GetNormalsAttr().Get(code), geom.GetNormalsInterpolation()
    else:
        return None
    n = corner_values(values, interp, mesh.counts, mesh.indices)
    if n is None or n.shape[1] != 3:
        return None
    return unit(n @ np.linalg.inv(m[:3, :3]).T)


def _read_mesh(file: str, stage, target: Target):
    from pxr import UsdGeom

    prim = stage.GetPrimAtPath(target.path)
    geom = UsdGeom.Mesh(prim)
    if geom.GetFaceVertexIndicesAttr().GetNumTimeSamples() or (
        geom.GetFaceVertexCountsAttr().GetNumTimeSamples()
    ):
        raise MeshError(file, "time-sampled topology is not supported", field=target.path)
    counts = np.asarray(geom.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
    indices = np.asarray(geom.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
    n_points = len(geom.GetPointsAttr().Get())
    if (
        counts.size == 0
        or counts.min() < 3
        or counts.sum() != indices.size
        or indices.min() < 0
        or indices.max() >= n_points
    ):
        raise MeshError(file, "faces do not describe polygons of its points", field=target.path)
    times = sorted(set(transform_times(prim)) | set(geom.GetPointsAttr().GetTimeSamples()))
    tri = triangulate(counts, indices)
    m0 = _world(prim, _code(times[0] if times else None))
    left = geom.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
    if left != (np.linalg.det(m0[:3, :3]) < 0):
        tri = tri[:, ::-1]
    return _Mesh(
        file,
        target,
        prim,
        counts,
        indices,
        np.ascontiguousarray(tri),
        corner_st(geom, counts, indices),
        tuple(float(t) for t in times),
        bool(times),
    )


def _code(t: float | None):
    from pxr import Usd

    return Usd.TimeCode.Default() if t is None else Usd.TimeCode(t)


def _owned_root(file: str, stage) -> str:
    from pxr import UsdGeom

    default = stage.GetDefaultPrim()
    usable = default and not default.IsA(UsdGeom.Gprim) and not default.IsInstance()
    root = f"{default.GetPath()}/{C.LAYER_SCOPE}" if usable else f"/{C.LAYER_SCOPE}"
    if stage.GetPrimAtPath(root):
        raise MeshError(
            file, "already holds an hdt mapping (map the asset it was made from)", field=root
        )
    return root


def _unwrap(file: str, mesh: _Mesh, points: np.ndarray) -> tuple[np.ndarray, int]:
    """xatlas coordinates per authored corner and the chart count; refuses a polygon split
    between charts."""
    tri_uv, info = unwrap(points, mesh.indices[mesh.tri])
    corner_uv = np.zeros((mesh.indices.size, 2))
    corner_uv[mesh.tri.ravel()] = tri_uv
    if np.abs(corner_uv[mesh.tri.ravel()] - tri_uv).max(initial=0.0) > 1e-6:
        raise MeshError(
            file,
            "xatlas split some polygons between UV charts; author UVs or use --flatten",
            field=mesh.target.path,
        )
    return corner_uv, int(info["charts"])


#: odd 64-bit multipliers mixing a key row's words into one hash
_MIX = np.array([0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9], dtype=np.uint64)


def group_rows(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group equal rows of ``keys`` (N, K) uint32: the first row of each group and the
    group of every row, (G,) and (N,) int64.

    Rows are hashed to one uint64 and sorted (much faster than ``np.unique(axis=0)``
    on 3M rows); a collision, checked row by row, falls back to the exact grouping.
    """
    words = keys.astype(np.uint64)
    h = np.zeros(keys.shape[0], dtype=np.uint64)
    for k in range(words.shape[1]):
        h = (h ^ words[:, k]) * _MIX[k % _MIX.size]
        h ^= h >> np.uint64(29)
    _, first, group = np.unique(h, return_index=True, return_inverse=True)
    group = group.ravel().astype(np.int64)
    if not np.array_equal(keys[first[group]], keys):
        _, first, group = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        group = group.ravel().astype(np.int64)
    return first.astype(np.int64), group


def _camera_at(camera: Camera, t: float | None) -> np.ndarray:
    """The camera position at ``t``: its samples interpolated linearly, as USD reads them."""
    if not camera.animated or t is None:
        return camera.positions[0]
    times = np.asarray(camera.times)
    return np.array([np.interp(t, times, camera.positions[:, k]) for k in range(3)])


def map_layered(
    mesh_path: str | Path,
    store_path: str | Path,
    params: MapParams,
    out_path: str | Path,
    progress: ProgressFn | None = None,
) -> dict:
    """Map the targeted meshes of a USD asset into an override layer ``out_path``.

    Writes ``out_path`` (sublayering ``mesh_path``) and ``<out stem>.baked.exr``
    atomically; on an error nothing is left. See the module docstring for what
    is written; the summary has one entry per mapped mesh and per-step seconds.
    """
    from pxr import UsdGeom

    mesh_path, out_path = Path(mesh_path), Path(out_path)
    file = str(mesh_path)
    if params.meters_per_unit is not None:
        raise ParameterError(
            "meters_per_unit", "only with flatten: an override layer keeps the asset's units"
        )
    timings = dict.fromkeys(("read", "uv", "scene", "tangents", "angles", "bake"), 0.0)
    steps = 7
    clock = time.perf_counter()

    def lap(step: str, done: int) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[step] = round(timings[step] + now - clock, 4)
        clock = now
        report(progress, done, steps, step)

    store = open_source(store_path)  # a store, or a .btf read in place
    source_map(store, params.synthesis)
    stage = open_usd(mesh_path)
    root = _owned_root(file, stage)
    targets = select_targets(file, stage, split_list(params.prims), params.material)
    meshes = [_read_mesh(file, stage, t) for t in targets]
    first = [_world_points(m, _code(m.times[0] if m.times else None))[0] for m in meshes]
    lap("read", 1)

    unwrap_charts = 0
    for m, pw in zip(meshes, first, strict=True):
        if m.corner_uv is None or params.unwrap == "always":
            if params.unwrap == "never":
                raise MeshError(file, "mesh has no UVs and unwrap is never", field=m.target.path)
            m.corner_uv, charts = _unwrap(file, m, pw)
            m.unwrapped, unwrap_charts = True, unwrap_charts + charts
    per_uv = [
        world_per_uv(pw, m.indices[m.tri], m.corner_uv[m.tri.ravel()])
        for m, pw in zip(meshes, first, strict=True)
    ]
    for m, s in zip(meshes, per_uv, strict=True):
        if s <= 0.0:
            raise MeshError(file, "the UV layout has no area", field=m.target.path)
    tile = _tile_size(params, meshes, first, per_uv)
    for m, s in zip(meshes, per_uv, strict=True):
        if m.unwrapped or params.tile_size is not None:
            m.corner_uv = m.corner_uv * (s / tile)
    lap("uv", 2)

    all_points = np.concatenate(first)
    up = str(UsdGeom.GetStageUpAxis(stage))
    scene_to_frame = None if up == "Y" else up_axis_matrix(stage).T
    scene = resolve_scene(params, all_points, Frame(up, np.eye(3), scene_to_frame, stage, file))
    times = sorted({t for m in meshes for t in m.times} | set(scene.camera.times))
    lap("scene", 3)

    overrides, parts, summaries = [], [], []
    for m in meshes:
        o, part, info = _map_one(m, scene, times, timings)
        overrides.append(o)
        parts.append(part)
        summaries.append(info)
    clock = time.perf_counter()
    report(progress, 5, steps, "bake")

    working = store.attrs["colorspace"]["working"]
    described = _bake_scene(
        out_path,
        parts,
        scene,
        Material(
            store=Path(store_path).resolve(),
            synthesis=params.synthesis,
            tile_size=tile,
            working_colorspace=working,
            light_count=len(scene.lights),
        ),
    )
    pixels, bake_info = bake_texture(described, store, params.bake_size)
    lap("bake", 6)
    texture_path = out_path.parent / f"{out_path.stem}.baked.exr"
    t0 = time.perf_counter()
    write_texture(texture_path, pixels, working)
    timings["write_texture"] = round(time.perf_counter() - t0, 4)
    try:
        t0 = time.perf_counter()
        write_override_layer(
            out_path,
            mesh_path,
            overrides,
            scene.camera,
            scene.lights,
            material_info(
                out_path, store_path, params.synthesis, tile, working, texture_path, bake_info
            ),
            root,
            all_points,
        )
        timings["write_usd"] = round(time.perf_counter() - t0, 4)
    except BaseException:
        texture_path.unlink(missing_ok=True)
        raise
    report(progress, steps, steps, "done")
    return {
        "asset": str(out_path),
        "layered": True,
        "sublayer": relative_asset_path(mesh_path, out_path.parent),
        "owned_root": root,
        "texture": str(texture_path),
        "mesh": file,
        "store": str(store_path),
        "synthesis": params.synthesis,
        "meshes": summaries,
        "faces": int(sum(m.counts.size for m in meshes)),
        "triangles": int(sum(m.tri.shape[0] for m in meshes)),
        "wedges": int(sum(s["wedges"] for s in summaries)),
        "unwrap": {"unwrapped_meshes": sum(m.unwrapped for m in meshes), "charts": unwrap_charts},
        "tile_size": tile,
        "up_axis": up,
        "time_samples": len(times),
        **scene.summary(),
        "below_horizon": {
            name: sum(s["below"][name] for s in summaries) for name in summaries[0]["below"]
        },
        "bake": {k: v for k, v in bake_info.items() if k != "seconds"},
        "seconds": timings,
        "params": params_summary(params),
    }


def _tile_size(params: MapParams, meshes, first, per_uv) -> float:
    """World units per tile: --tile-size; else sqrt(area) / 4 over the unwrapped meshes;
    else (existing UVs: [0, 1] = one tile) their overall world units per UV unit."""
    if params.tile_size is not None:
        return float(params.tile_size)
    unwrapped = [(m, pw) for m, pw in zip(meshes, first, strict=True) if m.unwrapped]
    if unwrapped:
        area = sum(_area(pw, m.indices[m.tri]) for m, pw in unwrapped)
        return float(np.sqrt(area)) / DEFAULT_TILES_ACROSS
    areas = np.array([_area(pw, m.indices[m.tri]) for m, pw in zip(meshes, first, strict=True)])
    uv_areas = areas / np.square(per_uv)
    return float(np.sqrt(areas.sum() / uv_areas.sum()))


def _area(points: np.ndarray, faces: np.ndarray) -> float:
    p = points[faces]
    return float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())


@dataclasses.dataclass(frozen=True)
class _Part:
    """One mesh's first time sample in world space, per wedge (for the bake)."""

    points: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    st: np.ndarray
    tangents: np.ndarray
    signs: np.ndarray
    view: DirectionAngles
    lights: list


def _map_one(m: _Mesh, scene, times: list[float], timings: dict) -> tuple:
    """Wedges, frames and angles of one mesh at every time code; its override and bake part."""
    t0 = time.perf_counter()
    codes = times or [None]
    normals = _corner_normals(m, _code(codes[0]), _world_points(m, _code(codes[0]))[1])
    keys = [m.indices[:, None].astype(np.uint32), m.corner_uv.astype(np.float32).view(np.uint32)]
    if normals is not None:
        keys.append(normals.astype(np.float32).view(np.uint32))
    wedge_corner, corner_wedge = group_rows(np.column_stack(keys))
    n_wedges = wedge_corner.size
    wedge_vertex = m.indices[wedge_corner]
    st = m.corner_uv[wedge_corner]
    tri_v = m.indices[m.tri]
    tri_w = np.ascontiguousarray(corner_wedge[m.tri])
    own = np.arange(n_wedges)

    def frames_at(code):
        pts, mx = _world_points(m, code)
        n = _corner_normals(m, code, mx)
        wn = vertex_normals(pts, tri_v)[wedge_vertex] if n is None else n[wedge_corner]
        return pts, mx, wn, tangent_frames(pts, tri_v, wn, st, own, tri_w.ravel())

    samples = [frames_at(_code(c)) for c in (codes if m.moving else codes[:1])]
    timings["tangents"] = round(timings["tangents"] + time.perf_counter() - t0, 4)
    t0 = time.perf_counter()
    angles: dict[str, list[DirectionAngles]] = {C.VIEW: []}
    for i in range(len(scene.lights)):
        angles[C.light_direction(i)] = []
    for k, c in enumerate(codes):
        pts, _mx, wn, fr = samples[k if m.moving else 0]
        at = pts[wedge_vertex]

        def angles_for(dirs, wn=wn, fr=fr):
            return surface_angles(wn, fr.tangents, fr.signs, own, dirs)

        angles[C.VIEW].append(angles_for(_camera_at(scene.camera, c)[None, :] - at))
        for i, light in enumerate(scene.lights):
            angles[C.light_direction(i)].append(angles_for(light.directions(at)))
    timings["angles"] = round(timings["angles"] + time.perf_counter() - t0, 4)
    pts0, mx0, wn0, fr0 = samples[0]
    det_sign = 1.0 if np.linalg.det(mx0[:3, :3]) > 0 else -1.0
    local = [unit(fr.tangents @ np.linalg.inv(mx[:3, :3])) for _p, mx, _n, fr in samples]
    override = MeshOverride(
        path=m.target.path,
        corner_wedge=corner_wedge,
        st=st,
        tangents=local,
        signs=fr0.signs * det_sign,
        angles=angles,
        times=tuple(times),
        tangent_times=tuple(times) if m.moving else (),
        bind=m.target.bind,
    )
    part = _Part(
        pts0[wedge_vertex],
        tri_w,
        wn0,
        st,
        fr0.tangents,
        fr0.signs,
        angles[C.VIEW][0],
        [angles[C.light_direction(i)][0] for i in range(len(scene.lights))],
    )
    info = {
        "path": m.target.path,
        "bound": list(m.target.bind),
        "faces": int(m.counts.size),
        "triangles": int(m.tri.shape[0]),
        "wedges": int(n_wedges),
        "authored_normals": normals is not None,
        "unwrapped": m.unwrapped,
        "moving": m.moving,
        "degenerate_uv_faces": fr0.degenerate_uv_faces,
        "fallback_wedges": fr0.fallback_wedges,
        "below": {name[0].lower() + name[1:]: a[0].below_count for name, a in angles.items()},
    }
    return override, part, info


def _bake_scene(out_path: Path, parts: list[_Part], scene, material: Material):
    """The :class:`~hdt_pipeline.asset.Scene` of every mapped mesh at the first sample."""
    offsets = np.cumsum([0] + [p.points.shape[0] for p in parts])[:-1]
    faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets, strict=True)])

    def cat(name):
        return np.concatenate([getattr(p, name) for p in parts])

    def cat_angles(items):
        return DirectionAngles(
            np.concatenate([a.theta for a in items]),
            np.concatenate([a.phi for a in items]),
            np.concatenate([a.below for a in items]),
        )

    first = Camera(scene.camera.matrices[:1], scene.camera.vfov)
    return corner_scene(
        out_path,
        cat("points"),
        faces,
        cat("normals"),
        cat("st"),
        faces.ravel(),
        cat("tangents"),
        cat("signs"),
        cat_angles([p.view for p in parts]),
        [cat_angles([p.lights[i] for p in parts]) for i in range(len(scene.lights))],
        first,
        scene.lights,
        material,
    )
