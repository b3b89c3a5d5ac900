"""``write_portable``: an asset's BTF as textures a renderer's shader reads, plus the shader.

Writes the package folder atomically (the layout: :mod:`hdt_pipeline.portable`):
reads the asset (positions, normals and tangents are required: the shader
builds its frame from them), opens the store (or ``.btf``) its material names, builds the
barycentric lookup (:mod:`hdt_pipeline.lookup.conditions`), picks the conditions
(:mod:`.atlas`), writes the textures (:mod:`.textures`), the manifest, the
shader ``hdt_btf.osl`` and a USD layer that adds the shader to the asset's
material beside its preview surface.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from importlib import resources
from pathlib import Path

import numpy as np

from .. import atomic
from ..asset import contract as C
from ..asset import read_asset
from ..colour import canonical_colorspace
from ..errors import MeshError, StoreError
from ..lookup.conditions import Barycentric, build_interpolation
from ..lookup.gains import tap_gains
from ..progress import ProgressFn
from ..schemas import validate
from ..store import open_source
from ..tiles import source_map
from . import manifest as M
from .atlas import (
    atlas_columns,
    cell_table,
    fill_atlas,
    grid_directions,
    touched_lights,
)
from .lookup_maps import CHANNELS, direction_map
from .params import PortableParams
from .textures import DATA_COLORSPACE, write_texture

SHADER = "hdt_btf.osl"
#: lights the shader takes (its parameters light0..light3)
MAX_LIGHTS = 4
FILES = {
    "atlas": "atlas.exr",
    "source_map": "source_map.exr",
    **{f"{s}_{part}": f"{s}_{part}.exr" for s in M.MAP_SETS for part in M.MAP_PARTS},
    "cells": "cells.exr",
    "shader": SHADER,
    "usd": "asset.usda",
}
#: the shader prim added under the asset's material
SHADER_PRIM = "btf"


def shader_source() -> Path:
    """The shipped ``hdt_btf.osl``."""
    return Path(str(resources.files("hdt_pipeline.portable").joinpath(SHADER)))


def check_asset(scene, asset: Path) -> None:
    """InputError unless the asset's store exists and it has at most MAX_LIGHTS lights."""
    where = f"{C.MATERIAL}.{C.STORE}"
    if not scene.material.store.exists():
        raise MeshError(
            str(asset), f"names a store that is not there: {scene.material.store}", field=where
        )
    if len(scene.lights) > MAX_LIGHTS:
        raise MeshError(
            str(asset),
            f"has {len(scene.lights)} lights; the OSL shader takes at most {MAX_LIGHTS}",
            field=C.SCENE,
        )


def _working_colorspace(scene, store, asset: Path) -> str:
    working = store.attrs["colorspace"]["working"]
    config = store.attrs["colorspace"]["config"]
    claimed = scene.material.working_colorspace
    if claimed and canonical_colorspace(claimed, config, str(asset)) != canonical_colorspace(
        working, config, str(store.path)
    ):
        raise StoreError(
            str(asset),
            f"material says {claimed!r} but its store holds {working!r}",
            field=f"{C.MATERIAL}.{C.WORKING_COLORSPACE}",
        )
    return working


def _directions_deg(xy_dirs: np.ndarray) -> list[list[float]]:
    return [[float(np.degrees(t)), float(np.degrees(p))] for t, p in xy_dirs]


def light_parameters(scene, channels: int) -> list[dict]:
    """The scene's lights as JSON: kind, vector, radiance (RGB; a grey store's mean)."""
    out = []
    for light in scene.lights:
        rad = light.radiance
        if channels == 1:
            rad = np.full(3, rad.mean())
        out.append(
            {"kind": light.kind, "vector": list(light.vector), "radiance": [float(x) for x in rad]}
        )
    return out


def _relative(path: Path, folder: Path) -> str:
    return os.path.relpath(path.resolve(), folder.resolve()).replace(os.sep, "/")


def _manifest(scene, store, method: Barycentric, held, columns: int, smap, n: int, paths) -> dict:
    """The manifest; ``paths`` = (asset, package folder, working colour space)."""
    asset, out, colorspace = paths
    h, w, c = store.shape
    return {
        "schema": M.SCHEMA,
        "asset": _relative(asset, out),
        "store": _relative(store.path, out),
        "synthesis": scene.material.synthesis,
        "working_colorspace": colorspace,
        "interpolation": "barycentric",
        "exemplar": {"width": int(w), "height": int(h), "channels": int(c)},
        "tile": {"width": int(smap.shape[1]), "height": int(smap.shape[0])},
        "atlas": {"cells": int(held.size * method.views.vertices.shape[0]), "columns": columns},
        "maps": {"size": n, "channels": list(CHANNELS)},
        "view_directions": _directions_deg(grid_directions(method.views)),
        "light_directions": _directions_deg(grid_directions(method.lights)),
        "light_directions_held": [int(i) for i in held],
        "lights": light_parameters(scene, c),
        "files": dict(FILES),
    }


def write_portable(
    asset_path: str | Path,
    out: str | Path,
    params: PortableParams,
    progress: ProgressFn | None = None,
) -> dict:
    """Write the portable package of ``asset_path`` into the folder ``out``.

    Returns
    -------
    dict : ``out``, ``files``, ``bytes`` (package), ``store_bytes`` (the full store),
        ``conditions_held`` of ``conditions_total``, ``light_directions_held``,
        ``seconds`` per step

    Raises
    ------
    InputError : no tangents or normals, a store that is missing or holds another
        colour space, a grid the barycentric lookup cannot take, more than
        ``MAX_LIGHTS`` lights. Nothing is written then.
    """
    asset_path, out = Path(asset_path), Path(out)
    seconds: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        seconds[name] = round(now - clock, 4)
        clock = now

    scene = read_asset(asset_path, angles=False)
    check_asset(scene, asset_path)
    store = open_source(scene.material.store)  # a store, or a .btf read in place
    colorspace = _working_colorspace(scene, store, asset_path)
    method = build_interpolation("barycentric", store.conditions)
    smap = source_map(store, scene.material.synthesis)
    lap("read")
    held = touched_lights(scene, method)
    n_views = method.views.vertices.shape[0]
    n_lights = method.lights.vertices.shape[0]
    table = cell_table(n_views, n_lights, held)
    rows = method.condition_of[:, held].reshape(-1)
    h, w, _ = store.shape
    columns = atlas_columns(rows.size, h, w)
    lap("select")
    atlas = fill_atlas(store, rows, columns, progress)
    lap("atlas")
    n = params.map_size
    maps = {"view": direction_map(method.views, n), "light": direction_map(method.lights, n)}
    lap("maps")
    cells = np.zeros((n_views, n_lights, 3), np.float32)
    cells[..., 0] = table
    # the lookup's own gain of each cell's condition (its horizon guard included)
    cells[..., 1] = tap_gains(store.conditions)[method.condition_of]
    smap_px = np.zeros((*smap.shape[:2], 3), np.float32)
    smap_px[..., :2] = smap

    doc = _manifest(scene, store, method, held, columns, smap, n, (asset_path, out, colorspace))
    validate(doc, "portable", out / M.MANIFEST)
    with atomic.writing(out, folder=True) as tmp:
        write_texture(tmp / FILES["atlas"], atlas, colorspace, "half")
        write_texture(tmp / FILES["source_map"], smap_px, DATA_COLORSPACE, "float")
        for key, dmap in maps.items():
            # three RGB files (renderers' texture lookups return at most RGBA; EXR sorts
            # channels by name, so they keep R, G, B and the manifest says what they hold)
            for k, part in enumerate(M.MAP_PARTS):
                px = dmap[..., 3 * k : 3 * k + 3]
                write_texture(tmp / FILES[f"{key}_{part}"], px, DATA_COLORSPACE, "float")
        write_texture(tmp / FILES["cells"], cells, DATA_COLORSPACE, "float")
        shutil.copyfile(shader_source(), tmp / SHADER)
        (tmp / M.MANIFEST).write_text(json.dumps(doc, indent=1) + "\n")
        _write_layer(tmp / FILES["usd"], asset_path, doc)
        M.read_manifest(tmp)
        files = sorted(p.name for p in tmp.iterdir())
        size = sum(p.stat().st_size for p in tmp.iterdir())
    lap("write")
    store_bytes = (
        store.path.stat().st_size
        if store.path.is_file()  # a .btf
        else sum(p.stat().st_size for p in store.path.rglob("*") if p.is_file())
    )
    return {
        "asset": str(asset_path),
        "out": str(out),
        "files": files,
        "bytes": size,
        "store_bytes": store_bytes,
        "conditions_held": int(rows.size),
        "conditions_total": store.n,
        "light_directions_held": int(held.size),
        "light_directions_total": int(n_lights),
        "view_directions": int(n_views),
        "map_size": n,
        "colorspace": colorspace,
        "seconds": seconds,
    }


def shader_inputs(doc: dict) -> dict[str, tuple[str, object]]:
    """The shader's parameters from a manifest: name -> (USD type name, value).

    Texture names are relative to the package folder. The light vectors are in
    the asset's world space (a DCC hook replaces them with its own frame's).
    """
    ex = doc["exemplar"]
    out: dict[str, tuple[str, object]] = {
        f"{key}_file": ("asset", f"./{doc['files'][key]}") for key in M.TEXTURE_KEYS
    }
    out |= {
        "exemplar_width": ("int", ex["width"]),
        "exemplar_height": ("int", ex["height"]),
        "atlas_columns": ("int", doc["atlas"]["columns"]),
        "light_count": ("int", len(doc["lights"])),
    }
    for i, light in enumerate(doc["lights"]):
        out[f"light{i}_kind"] = ("int", 0 if light["kind"] == "distant" else 1)
        out[f"light{i}_vector"] = ("vector3f", tuple(light["vector"]))
        out[f"light{i}_radiance"] = ("color3f", tuple(light["radiance"]))
    return out


def _write_layer(path: Path, asset: Path, doc: dict) -> None:
    """A layer over the asset adding the OSL shader to its material (``outputs:osl:surface``)."""
    from pxr import Sdf, Usd, UsdGeom, UsdShade

    types = {
        "asset": Sdf.ValueTypeNames.Asset,
        "int": Sdf.ValueTypeNames.Int,
        "vector3f": Sdf.ValueTypeNames.Vector3f,
        "color3f": Sdf.ValueTypeNames.Color3f,
    }
    base = Usd.Stage.Open(str(asset), load=Usd.Stage.LoadNone)
    stage = Usd.Stage.CreateNew(str(path))
    stage.GetRootLayer().subLayerPaths.append(doc["asset"])
    # stage metadata is the root layer's: a DCC would take the sublayer's units and axis wrongly
    UsdGeom.SetStageUpAxis(stage, UsdGeom.GetStageUpAxis(base))
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.GetStageMetersPerUnit(base))
    stage.SetDefaultPrim(stage.OverridePrim(C.ROOT))
    mat = UsdShade.Material(stage.OverridePrim(C.MATERIAL))
    shader = UsdShade.Shader.Define(stage, f"{C.MATERIAL}/{SHADER_PRIM}")
    shader.SetSourceAsset(Sdf.AssetPath(f"./{doc['files']['shader']}"), "osl")
    for name, (kind, value) in shader_inputs(doc).items():
        v = Sdf.AssetPath(value) if kind == "asset" else value
        shader.CreateInput(name, types[kind]).Set(v)
    shader.CreateOutput("Ci", Sdf.ValueTypeNames.Token)
    mat.CreateSurfaceOutput("osl").ConnectToSource(shader.ConnectableAPI(), "Ci")
    stage.GetRootLayer().Save()
