"""What the viewer page holds: the conditions within a budget, as the portable package's arrays.

The same pieces as the OSL package (:mod:`hdt_pipeline.portable`): an atlas of
exemplar images, the synthesis source map, the view and light direction maps
(:mod:`hdt_pipeline.portable.lookup_maps`) and the cell table. The package
holds the light directions the asset's fixed lights reach; the viewer lets the
light move, so it holds every view direction times the light directions a
*budget* of conditions allows (default: the analysis's kept count): for an
asset those its lights use most on its surface (the measure the package picks
its light directions by), for a store those with the most kept conditions.
The barycentric lookup is then built over the held conditions only: with
every condition held it is exactly ``hdt render --interp barycentric``; with
fewer, the dropped light directions are left out of the triangulation (listed
in the page) rather than leaving holes in it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..asset import Scene
from ..errors import InputError
from ..lookup.conditions import Barycentric, build_interpolation
from ..lookup.gains import tap_gains
from ..portable.atlas import BATCH, grid_directions, light_usage
from ..portable.lookup_maps import direction_map
from ..progress import ProgressFn, report
from ..store import Store, groups, has_group, read_conditions, read_group
from ..tiles import source_map

#: largest side of one atlas layer (texels): WebGL2 guarantees 2048, software GL 8192
LAYER_SIZE = 2048


@dataclasses.dataclass(frozen=True)
class ViewerData:
    """Arrays (name -> float32/float16/int array) and the JSON-ready description of the page."""

    arrays: dict[str, np.ndarray]
    meta: dict


def _kept(store: Store) -> np.ndarray:
    if not has_group(store.path, groups.ANALYSIS):
        raise InputError(
            str(store.path), "has no analysis (run `hdt analyze` first)", field=groups.ANALYSIS
        )
    arrays, _ = read_group(store.path, groups.ANALYSIS, only=("kept",))
    return np.asarray(arrays["kept"], np.int64)


def held_lights(
    store: Store, full: Barycentric, budget: int | None, usage: np.ndarray | None = None
) -> tuple[np.ndarray, int]:
    """Light-direction indices (into ``full``'s light set, the store's barycentric lookup)
    that the budget holds: ranked by ``usage`` (n_lights,) when given (an asset's: how much
    its lit surface blends each, :func:`hdt_pipeline.portable.atlas.light_usage`), else by
    how many of their conditions the analysis kept.

    Returns the sorted indices (int64) and the budget used. Raises InputError when
    the budget is smaller than one light direction's conditions (every view).
    """
    n_views, n_lights = full.condition_of.shape
    kept = _kept(store)
    budget = int(kept.size) if budget is None else int(budget)
    k = budget // n_views
    if k < 1:
        raise InputError(
            "--budget",
            f"{budget} conditions hold no light direction: one needs {n_views} (every view)",
            field="budget",
        )
    if k >= n_lights:
        return np.arange(n_lights, dtype=np.int64), budget
    is_kept = np.zeros(store.n, bool)
    is_kept[kept] = True
    score = is_kept[full.condition_of].sum(axis=0) if usage is None else usage
    order = np.lexsort((np.arange(n_lights), -score))
    return np.sort(order[:k]).astype(np.int64), budget


def pack_layers(n_cells: int, height: int, width: int) -> tuple[int, int, int]:
    """``(columns, rows, layers)``: cells per layer row and column, and layers, of the atlas."""
    columns = max(1, min(LAYER_SIZE // width, n_cells))
    rows = max(1, min(LAYER_SIZE // height, -(-n_cells // columns)))
    return columns, rows, -(-n_cells // (columns * rows))


def fill_layers(store: Store, rows: np.ndarray, packing, progress: ProgressFn | None) -> np.ndarray:
    """(layers, rows * H, columns * W, 3) float16: condition ``rows[k]`` in cell k, the
    cells filled row by row, layer by layer (``packing``: :func:`pack_layers`'s).

    Read in batches of :data:`~hdt_pipeline.portable.atlas.BATCH` conditions, each
    written straight into its cell (a float16 store's texels as stored).
    """
    h, w, c = store.shape
    columns, n_rows, layers = packing
    out = np.zeros((layers, n_rows * h, columns * w, 3), np.float16)
    for lo in range(0, rows.size, BATCH):
        texels = read_conditions(store, rows[lo : lo + BATCH])
        for k, tex in enumerate(texels, start=lo):
            layer, rest = divmod(k, columns * n_rows)
            r, col = divmod(rest, columns)
            cell = np.s_[layer, r * h : (r + 1) * h, col * w : (col + 1) * w]
            out[cell] = tex if c == 3 else tex[..., :1]
        report(progress, min(lo + BATCH, rows.size), rows.size, "atlas")
    return out


def viewer_data(
    store: Store,
    synthesis: str | None,
    budget: int | None,
    map_size: int,
    scene: Scene | None = None,
    progress: ProgressFn | None = None,
) -> ViewerData:
    """The conditions, maps and tile the page draws a store's BTF from.

    ``synthesis``: as :func:`synthesis_of_store` takes it (None: the store's only one);
    ``scene``: an asset's, whose lights' usage ranks the light directions.

    Arrays: ``atlas`` (layers, rows*H, columns*W, 3) float16, ``source_map``
    (Ho, Wo, 2) float32, ``view_map`` / ``light_map`` (n, n, 9) float32
    (:data:`~hdt_pipeline.portable.lookup_maps.CHANNELS`), ``cells``
    (n_views, n_lights, 2) float32 (atlas cell, the condition's gain ``tap_gains``).
    """
    full = build_interpolation("barycentric", store.conditions)
    usage = None if scene is None else light_usage(scene, full)
    held, budget = held_lights(store, full, budget, usage)
    synthesis = synthesis_of_store(store, synthesis)
    rows = full.condition_of[:, held].reshape(-1)
    method = build_interpolation("barycentric", store.conditions[rows])
    cells = method.condition_of
    h, w, _ = store.shape
    packing = pack_layers(rows.size, h, w)
    atlas = fill_layers(store, rows, packing, progress)
    smap = source_map(store, synthesis).astype(np.float32)
    # the lookup's own gain of each cell's condition (its horizon guard included)
    gains = tap_gains(store.conditions[rows])[cells]
    cell_table = np.stack([cells.astype(np.float32), gains.astype(np.float32)], axis=-1)
    arrays = {
        "atlas": atlas,
        "source_map": smap,
        "view_map": direction_map(method.views, map_size),
        "light_map": direction_map(method.lights, map_size),
        "cells": cell_table,
    }
    all_lights = grid_directions(full.lights)
    dropped = np.setdiff1d(np.arange(all_lights.shape[0]), held)
    meta = {
        "store": store.path.name,
        "synthesis": synthesis,
        "exemplar": {"width": int(w), "height": int(h)},
        "tile": {"width": int(smap.shape[1]), "height": int(smap.shape[0])},
        "atlas": dict(zip(("columns", "rows", "layers"), packing, strict=True)),
        "budget": budget,
        "conditions_total": int(store.n),
        "conditions_held": int(rows.size),
        "condition_rows": [int(r) for r in rows],
        "view_directions": np.degrees(grid_directions(method.views)).round(4).tolist(),
        "light_directions": np.degrees(grid_directions(method.lights)).round(4).tolist(),
        "dropped_light_directions": np.degrees(all_lights[dropped]).round(4).tolist(),
        "map_size": int(map_size),
    }
    return ViewerData(arrays, meta)


def synthesis_of_store(store: Store, name: str | None) -> str:
    """The synthesis to show: ``name`` ("none": the exemplar), or the store's only one."""
    folder = store.path / groups.SYNTHESES
    names = sorted(p.name for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []
    if name == "none" or (name is not None and name in names):
        return name
    if name is None and len(names) == 1:
        return names[0]
    what = f"has no synthesis {name!r}" if name else "has no synthesis (run `hdt synthesize`)"
    if name is None and len(names) > 1:
        what = f"has several syntheses {names}: choose one with --synthesis"
    raise InputError(str(store.path), what, field=groups.SYNTHESES)
