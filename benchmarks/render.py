"""Benchmark of ``hdt render``: accuracy against the capture oracle, and speed.

Accuracy
    Stores captured from the procedural oracle
    (:func:`hdt_pipeline.capture.render_conditions`) on grids of several
    densities, light-only (view at the normal) and full (view x light). Random
    conditions *off* the grid (theta up to 60 degrees) are evaluated through the
    renderer's own lookup (:func:`hdt_pipeline.render.render.evaluate`: taps,
    store read, gather and bilinear filter at texel centres) and compared with
    the oracle rendered at exactly those conditions: relative mean absolute
    error ``mean|ours - oracle| / mean(oracle)`` per interpolation mode.

Speed
    A UV sphere of >= 100k triangles mapped with ``hdt map`` (one distant light),
    rendered at 1024 x 1024 (512 x 512 with ``--quick``) with each
    interpolation mode; cold = the first frame in the process, warm = the best of
    the next ones. The fraction of conditions read is reported. Baseline in the
    same run: the same frame with ``nearest``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from hdt_pipeline.capture import capture_store, render_conditions
from hdt_pipeline.grids import to_vector
from hdt_pipeline.progress import ProgressFn, report
from hdt_pipeline.store import open_store

from . import BenchResult, Table

MATERIAL = "towel"
MODES = ("nearest", "idw", "barycentric", "cubic")
#: Frame-time target of the issue, seconds, warm, for the full-size frame.
TARGET_SECONDS = 1.0


def _off_grid_queries(n: int, light_only: bool, rng: np.random.Generator) -> np.ndarray:
    q = np.stack([rng.uniform(0, np.radians(60), (2, n)), rng.uniform(0, 2 * np.pi, (2, n))], -1)
    cond = np.concatenate([q[0], q[1]], axis=1)
    if light_only:
        cond[:, :2] = 0.0
    return cond


def accuracy_table(quick: bool, workdir: Path, progress: ProgressFn | None) -> tuple[Table, dict]:
    """Relative error vs interpolation mode vs grid density."""
    from hdt_pipeline.lookup.conditions import build_interpolation
    from hdt_pipeline.lookup.shading import evaluate
    from hdt_pipeline.tiles import identity_map

    size = 16 if quick else 32
    n_queries = 24 if quick else 96
    grids = (
        ["coarse-light", "medium-light", "coarse", "medium"]
        if quick
        else [
            "coarse-light",
            "medium-light",
            "ubo81-light",
            "paper127-light",
            "coarse",
            "medium",
            "ubo81",
            "paper127",
        ]
    )
    rng = np.random.default_rng(7)
    rows, beats = [], {}
    centres = (np.arange(size) + 0.5) / size
    ss, tt = np.meshgrid(centres, 1.0 - centres)
    st = np.stack([ss.ravel(), tt.ravel()], axis=1)
    for i, name in enumerate(grids):
        report(progress, i, len(grids), f"accuracy {name}")
        store = open_store(capture_store(workdir / f"{name}.hdt", MATERIAL, name, size))
        queries = _off_grid_queries(n_queries, name.endswith("-light"), rng)
        truth = render_conditions(MATERIAL, queries, size)
        errors = {}
        for mode in MODES:
            method = build_interpolation(mode, store.conditions)
            est = np.empty_like(truth)
            for k, q in enumerate(queries):
                m = st.shape[0]
                view = np.broadcast_to(to_vector(q[0], q[1]), (m, 3))
                light = np.broadcast_to(to_vector(q[2], q[3]), (m, 1, 3))
                values, _ = evaluate(
                    store, identity_map(size, size), method, st, view, light, np.ones((m, 1, 3))
                )
                est[k] = values.reshape(size, size, 3)
            errors[mode] = float(np.abs(est - truth).mean() / truth.mean())
        rows.append([name, store.n, *(errors[m] for m in MODES)])
        beats[name] = errors["barycentric"] <= errors["nearest"]
    table = Table(
        title=f"render: BTF error off the grid (relative MAE vs the oracle, {MATERIAL}, "
        f"{size} px, {n_queries} random conditions, theta <= 60 deg)",
        columns=["grid", "conditions", *MODES],
        rows=rows,
        note="Evaluated through the renderer's lookup (taps, store read, source map, bilinear). "
        "`-light` grids keep the view at the normal.",
    )
    return table, beats


def uv_sphere(rings: int, segments: int, tiles: float):
    """A unit UV sphere, Y up, outward-facing triangles.

    Returns points (V, 3), triangles (F, 3) int, per-vertex st (V, 2) in tile units
    (2 x ``tiles`` around, ``tiles`` pole to pole; the seam column is duplicated).
    The points are also the unit normals.
    """
    theta = np.linspace(0.0, np.pi, rings + 1)
    phi = np.linspace(0.0, 2 * np.pi, segments + 1)
    tt, pp = np.meshgrid(theta, phi, indexing="ij")
    pts = np.stack([np.sin(tt) * np.cos(pp), np.cos(tt), -np.sin(tt) * np.sin(pp)], -1)
    st = np.stack([pp / (2 * np.pi) * 2 * tiles, (1 - tt / np.pi) * tiles], -1)
    idx = np.arange((rings + 1) * (segments + 1)).reshape(rings + 1, segments + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])
    return pts.reshape(-1, 3), faces, st.reshape(-1, 2)


def write_obj(path: Path, points: np.ndarray, faces: np.ndarray, st: np.ndarray) -> Path:
    """A triangle mesh with per-vertex UVs as OBJ (``f v/vt``, 1-based)."""
    with open(path, "w") as f:
        np.savetxt(f, points, fmt="v %.7f %.7f %.7f")
        np.savetxt(f, st, fmt="vt %.7f %.7f")
        np.savetxt(f, np.repeat(faces + 1, 2, axis=1), fmt="f %d/%d %d/%d %d/%d")
    return path


def speed_table(quick: bool, workdir: Path, progress: ProgressFn | None) -> tuple[Table, dict]:
    """Frame times of a >= 100k-triangle sphere per interpolation mode."""
    from hdt_pipeline.asset import Light, read_asset
    from hdt_pipeline.mapping import MapParams, map_mesh
    from hdt_pipeline.render import RenderParams, render_scene

    size = 512 if quick else 1024
    store_path = capture_store(workdir / "speed.hdt", MATERIAL, "medium", 32)
    points, faces, st = uv_sphere(200, 256, 4.0)
    n_tri = int(faces.shape[0])
    write_obj(workdir / "sphere.obj", points, faces, st)
    asset = workdir / "sphere.usda"
    map_mesh(
        workdir / "sphere.obj",
        store_path,
        MapParams(
            camera_pos=(0.0, 0.6, 2.9),
            fov=45.0,
            bake_size=64,
            lights=(Light("distant", (1.0, 1.0, 1.0)),),
        ),
        asset,
    )
    scene = read_asset(asset)
    store = open_store(store_path)
    rows, times = [], {}
    for i, mode in enumerate(MODES):
        report(progress, i, len(MODES), f"speed {mode}")
        params = RenderParams(width=size, height=size, interp=mode)
        t0 = time.perf_counter()
        _, stats = render_scene(scene, store, params)
        cold = time.perf_counter() - t0
        warm = []
        for _ in range(2 if quick else 3):
            t0 = time.perf_counter()
            _, stats = render_scene(scene, store, params)
            warm.append(time.perf_counter() - t0)
        times[mode] = min(warm)
        steps = ", ".join(f"{k} {v * 1000:.0f}" for k, v in stats["seconds"].items())
        rows.append(
            [
                mode,
                cold,
                min(warm),
                stats["pixels_covered"],
                f"{stats['conditions_read']} / {stats['conditions_total']}",
                stats["conditions_read"] / stats["conditions_total"],
                steps,
            ]
        )
    checks = {
        "conditions read < total (barycentric)": rows[-1][5] < 1.0,
    }
    if not quick:
        checks[f"1024x1024 barycentric frame of {n_tri} triangles <= {TARGET_SECONDS:g} s warm"] = (
            times["barycentric"] <= TARGET_SECONDS
        )
    table = Table(
        title=f"render: frame time, {size}x{size}, UV sphere of {n_tri} triangles, one distant "
        "light, medium grid (3025 conditions, 32 px)",
        columns=[
            "interp",
            "cold s",
            "warm s",
            "pixels",
            "conditions read",
            "fraction read",
            "warm steps (ms)",
        ],
        rows=rows,
        note=f"barycentric / nearest warm time: {times['barycentric'] / times['nearest']:.2f}. "
        "Cold = first frame of the process (kernels loaded from numba's cache, store read).",
    )
    return table, checks


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    acc, beats = accuracy_table(quick, workdir, progress)
    speed, checks = speed_table(quick, workdir, progress)
    checks["barycentric error <= nearest error on every grid"] = all(beats.values())
    return BenchResult(stage="render", tables=[acc, speed], checks=checks)
