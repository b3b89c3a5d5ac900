"""``map_mesh``: mesh file + store -> OpenUSD asset with per-vertex BTF angles.

Steps (each timed in the summary): read, cleanup (pymeshlab), UVs (kept or
xatlas), wedges, normals and tangent frames, scene (camera and lights),
angles, bake (the texture the preview material shows), USD write.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import numpy as np

from ..asset import (
    AssetGeometry,
    Camera,
    DirectionAngles,
    Material,
    corner_scene,
    write_asset,
)
from ..errors import MeshError, ParameterError
from ..progress import ProgressFn, report
from ..store import open_source
from ..tiles import source_map
from .angles import surface_angles
from .bake import bake_texture
from .cleanup import clean_mesh
from .meshio import USD_SUFFIXES, open_usd, read_mesh, up_axis_matrix
from .params import DEFAULT_TILES_ACROSS, MapParams, params_summary
from .scene import Frame, resolve_scene
from .tangents import tangent_frames, vertex_normals
from .targets import split_list
from .texture import material_info, write_texture
from .unwrap import unwrap, weld_wedges, world_per_uv

ASSET_SUFFIXES = (".usda", ".usd", ".usdc")


@contextlib.contextmanager
def _timed(timings: dict[str, float], step: str):
    t0 = time.perf_counter()
    yield
    timings[step] = round(time.perf_counter() - t0, 4)


def flattened_frame(mesh_path: Path) -> Frame:
    """The :class:`Frame` of a flattened asset: Y up, a Z-up USD input turned to it."""
    if mesh_path.suffix.lower() not in USD_SUFFIXES:
        return Frame()
    stage = open_usd(mesh_path)
    return Frame("Y", up_axis_matrix(stage)[:3, :3], None, stage, str(mesh_path))


def map_mesh(
    mesh_path: str | Path,
    store_path: str | Path,
    params: MapParams,
    out_path: str | Path,
    progress: ProgressFn | None = None,
) -> dict:
    """Map a mesh: write ``out_path`` (.usda/.usd/.usdc) and its baked texture beside it.

    The baked texture is ``<out stem>.baked.exr`` (tiled, mip-mapped, in the
    store's working colour space). Both files are written atomically; on an
    error nothing is left.

    Returns
    -------
    dict : JSON-ready summary (counts, unwrap, tile size, below-horizon counts,
        bake, per-step seconds).

    Raises
    ------
    InputError subclasses : bad mesh, store, synthesis, scene or parameters.
    """
    out_path = Path(out_path)
    if out_path.suffix.lower() not in ASSET_SUFFIXES:
        raise ParameterError("out", f"expected a {'/'.join(ASSET_SUFFIXES)} path, got {out_path}")
    if Path(mesh_path).suffix.lower() in USD_SUFFIXES and not params.flatten:
        from .layered import map_layered

        return map_layered(mesh_path, store_path, params, out_path, progress)
    timings: dict[str, float] = {}
    steps = 9
    report(progress, 0, steps, "read")
    with _timed(timings, "read"):
        store = open_source(store_path)
        source_map(store, params.synthesis)  # fails early on an unknown synthesis
        mesh = read_mesh(mesh_path, split_list(params.prims), params.material)
        frame = flattened_frame(Path(mesh_path))
    report(progress, 1, steps, "cleanup")
    with _timed(timings, "cleanup"):
        mesh, cleanup_counts = clean_mesh(mesh)
        if mesh.n_faces == 0:
            raise MeshError(str(mesh_path), "no faces left after cleanup (all degenerate)")
    report(progress, 2, steps, "uv")
    with _timed(timings, "uv"):
        corner_uv, unwrap_info, tile_size = _texture_coordinates(mesh, params, mesh_path)
        st, wedge_vertex, corner_wedge = weld_wedges(mesh.faces, corner_uv)
    report(progress, 3, steps, "tangents")
    with _timed(timings, "tangents"):
        normals = vertex_normals(mesh.points, mesh.faces)
        frames = tangent_frames(mesh.points, mesh.faces, normals, st, wedge_vertex, corner_wedge)
    report(progress, 4, steps, "scene")
    with _timed(timings, "scene"):
        scene = resolve_scene(params, mesh.points, frame)
    report(progress, 5, steps, "angles")
    with _timed(timings, "angles"):

        def angles_for(dirs: np.ndarray) -> DirectionAngles:
            return surface_angles(normals, frames.tangents, frames.signs, wedge_vertex, dirs)

        view = [angles_for(pos[None, :] - mesh.points) for pos in scene.camera.positions]
        lights = [angles_for(light.directions(mesh.points)) for light in scene.lights]
    report(progress, 6, steps, "bake")
    working = store.attrs["colorspace"]["working"]
    with _timed(timings, "bake"):
        material = Material(
            store=Path(store_path).resolve(),
            synthesis=params.synthesis,
            tile_size=tile_size,
            working_colorspace=working,
            light_count=len(scene.lights),
        )
        first = Camera(scene.camera.matrices[:1], scene.camera.vfov)
        described = corner_scene(
            out_path,
            mesh.points,
            mesh.faces,
            normals,
            st,
            corner_wedge,
            frames.tangents,
            frames.signs,
            view[0],
            lights,
            first,
            scene.lights,
            material,
        )
        pixels, bake_info = bake_texture(described, store, params.bake_size)
    report(progress, 7, steps, "write")
    texture_path = out_path.parent / f"{out_path.stem}.baked.exr"
    mpu = params.meters_per_unit or mesh.meters_per_unit
    with _timed(timings, "write_texture"):
        write_texture(texture_path, pixels, working)
    try:
        with _timed(timings, "write_usd"):
            write_asset(
                out_path,
                AssetGeometry(
                    mesh.points,
                    mesh.faces,
                    normals,
                    st,
                    corner_wedge,
                    wedge_vertex,
                    frames.tangents,
                    frames.signs,
                ),
                view,
                lights,
                scene.camera,
                scene.lights,
                material_info(
                    out_path,
                    store_path,
                    params.synthesis,
                    tile_size,
                    working,
                    texture_path,
                    bake_info,
                ),
                meters_per_unit=mpu,
            )
    except BaseException:
        texture_path.unlink(missing_ok=True)
        raise
    report(progress, steps, steps, "done")
    return {
        "asset": str(out_path),
        "texture": str(texture_path),
        "mesh": str(mesh_path),
        "store": str(store_path),
        "synthesis": params.synthesis,
        "vertices": mesh.n_points,
        "faces": mesh.n_faces,
        "wedges": int(st.shape[0]),
        "cleanup": cleanup_counts,
        "unwrap": unwrap_info,
        "tile_size": tile_size,
        "meters_per_unit": mpu,
        "tangents": {
            "degenerate_uv_faces": frames.degenerate_uv_faces,
            "fallback_wedges": frames.fallback_wedges,
        },
        **scene.summary(),
        "below_horizon": {
            "view": [a.below_count for a in view],
            **{f"light{i}": a.below_count for i, a in enumerate(lights)},
        },
        "bake": {k: v for k, v in bake_info.items() if k != "seconds"},
        "seconds": timings,
        "params": params_summary(params),
    }


def _texture_coordinates(mesh, params: MapParams, mesh_path) -> tuple[np.ndarray, dict, float]:
    """Per-corner st in tile units, the unwrap report, and the tile size in world units."""
    need = params.unwrap == "always" or (params.unwrap == "auto" and mesh.corner_uv is None)
    if need:
        corner_uv, info = unwrap(mesh.points, mesh.faces)
        info = {"used": "xatlas", **info}
        per_uv = world_per_uv(mesh.points, mesh.faces, corner_uv)
        if params.tile_size is not None:
            tile = params.tile_size
        else:
            p = mesh.points[mesh.faces]
            area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
            tile = float(np.sqrt(area.sum())) / DEFAULT_TILES_ACROSS
    else:
        if mesh.corner_uv is None:
            raise MeshError(str(mesh_path), "mesh has no UVs and unwrap is never", field="uv")
        corner_uv = mesh.corner_uv
        info = {"used": "existing", "charts": None, "seconds": 0.0}
        per_uv = world_per_uv(mesh.points, mesh.faces, corner_uv)
        tile = params.tile_size if params.tile_size is not None else per_uv
    if per_uv <= 0.0 or tile <= 0.0:
        raise MeshError(str(mesh_path), "the UV layout has no area", field="uv")
    return corner_uv * (per_uv / tile), info, float(tile)
