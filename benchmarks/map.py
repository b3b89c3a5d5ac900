"""Benchmark of ``hdt map``: every step timed on a >= 100k-triangle mesh.

Mesh
    The procedural cushion (:func:`hdt_pipeline.mapping.cushion.cushion_mesh`)
    with 160 segments: 102,400 triangles (24 segments, 2,304 triangles, with
    ``--quick``), mapped with ``--unwrap always`` so xatlas runs, one distant
    light, onto a store captured from the procedural "weave" material on the
    coarse grid.

Steps
    read, cleanup (pymeshlab), uv (xatlas), tangents (normals + frames),
    angles (view + light), bake (512 px; 256 quick), texture write, USD write,
    as reported by :func:`~hdt_pipeline.mapping.map_mesh`; the written asset is
    then run through every UsdValidation validator.

Layered USD asset
    A USD asset of 100 quad-grid meshes (10,000 triangles each, 1,000,000 in
    all; 10 meshes of 1,000 with ``--quick``), each under its own transform
    (rotated, non-uniformly scaled), with authored UVs, Z up, centimetres;
    mapped into an override layer (``hdt map`` without ``--flatten``), every
    step timed as :func:`~hdt_pipeline.mapping.map_mesh` reports it, then the
    layer is read back by the renderer's reader (``read_asset``) and timed.

Angle kernel
    Baseline in the same run: the same angles computed with vectorized numpy in
    float64 (the reference), on 1M random directions; reported: both times, the
    ratio, the kernel's max error against the reference and its NaN count.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from hdt_pipeline.capture import capture_store
from hdt_pipeline.colour import to_display
from hdt_pipeline.colour_names import LINEAR_REC709
from hdt_pipeline.images import read_image, write_image
from hdt_pipeline.progress import ProgressFn, report

from . import BenchResult, Table

MATERIAL = "weave"
TILE_PX = 32


def _numpy_angles(n, t, sign, d):
    """Float64 numpy reference: theta per row, phi per row, below per row."""
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    cos = np.sum(n * d, axis=1)
    below = cos < 0
    theta = np.where(below, np.pi / 2, np.arccos(np.clip(cos, -1.0, 1.0)))
    b = sign[:, None] * np.cross(n, t)
    phi = np.mod(np.arctan2(np.sum(d * b, axis=1), np.sum(d * t, axis=1)), 2 * np.pi)
    return theta, phi, below


def _angle_kernel_table(rng: np.random.Generator, count: int) -> tuple[Table, dict[str, bool]]:
    from hdt_pipeline.mapping.angles import surface_angles

    n = rng.normal(size=(count, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = np.cross(n, rng.normal(size=(count, 3)))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    sign = np.where(rng.random(count) < 0.5, -1.0, 1.0)
    d = rng.normal(size=(count, 3)) * rng.uniform(0.01, 100.0, size=(count, 1))
    wv = np.arange(count)
    surface_angles(n[:10], t[:10], sign[:10], wv[:10], d[:10])  # compile / load the cache
    t0 = time.perf_counter()
    ours = surface_angles(n, t, sign, wv, d)
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    theta, phi, below = _numpy_angles(n, t, sign, d)
    t_ref = time.perf_counter() - t0
    dphi = np.abs(ours.phi.astype(np.float64) - phi) % (2 * np.pi)
    err_phi = float(np.max(np.minimum(dphi, 2 * np.pi - dphi)))
    err_theta = float(np.max(np.abs(ours.theta - theta)))
    nans = int(np.isnan(ours.theta).sum() + np.isnan(ours.phi).sum())
    table = Table(
        title=f"Angle kernel vs numpy float64 reference ({count:,} directions)",
        columns=["implementation", "seconds", "max dtheta (rad)", "max dphi (rad)", "NaN"],
        rows=[
            ["numba kernel (float32 out)", t_ours, err_theta, err_phi, nans],
            ["numpy float64 (baseline)", t_ref, 0.0, 0.0, 0],
        ],
        note=f"kernel / baseline time ratio: {t_ours / t_ref:.3g}",
    )
    checks = {
        "angle kernel within 1e-5 rad of the float64 reference": max(err_theta, err_phi) < 1e-5,
        "angle kernel gives no NaN": nans == 0,
        "below-horizon flags agree with the reference": bool(np.all(ours.below == below)),
        "angle kernel no slower than the numpy baseline": t_ours <= t_ref,
    }
    return table, checks


def _many_meshes_asset(path: Path, meshes: int, quads_x: int, quads_y: int) -> int:
    """A Z-up centimetre USD asset of ``meshes`` quad grids under their own transforms;
    returns the triangle count."""
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    rng = np.random.default_rng(1)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    xs, ys = np.linspace(0.0, 40.0, quads_x + 1), np.linspace(0.0, 20.0, quads_y + 1)
    gx, gy = np.meshgrid(xs, ys)
    points = np.column_stack([gx.ravel(), gy.ravel(), 2.0 * np.sin(gx.ravel() / 5.0)])
    i, j = np.meshgrid(np.arange(quads_x), np.arange(quads_y))
    v0 = (j * (quads_x + 1) + i).ravel()
    quads = np.column_stack([v0, v0 + 1, v0 + quads_x + 2, v0 + quads_x + 1])
    st = np.column_stack([gx.ravel() / 40.0, gy.ravel() / 20.0])
    for k in range(meshes):
        xf = UsdGeom.Xform.Define(stage, f"/World/part{k:03d}")
        xf.AddTranslateOp().Set(Gf.Vec3d(*(rng.uniform(-200, 200, 3))))
        xf.AddRotateXYZOp().Set(Gf.Vec3f(*(rng.uniform(0, 360, 3))))
        xf.AddScaleOp().Set(Gf.Vec3f(*(rng.uniform(0.5, 2.0, 3))))
        mesh = UsdGeom.Mesh.Define(stage, f"/World/part{k:03d}/mesh")
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(quads), 4, np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(quads.astype(np.int32).ravel()))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex
        )
        pv.Set(Vt.Vec2fArray.FromNumpy(st.astype(np.float32)))
    stage.GetRootLayer().Save()
    return meshes * 2 * len(quads)


def _layered_table(quick: bool, workdir: Path, store) -> tuple[Table, dict[str, bool]]:
    from hdt_pipeline.asset import Light, read_asset
    from hdt_pipeline.mapping import MapParams, map_mesh

    meshes, qx, qy = (10, 25, 20) if quick else (100, 100, 50)
    src = workdir / "parts.usdc"
    t0 = time.perf_counter()
    triangles = _many_meshes_asset(src, meshes, qx, qy)
    t_make = time.perf_counter() - t0
    out = workdir / "parts_layer.usdc"
    params = MapParams(
        camera_pos=(0.0, -900.0, 500.0),
        lights=(Light("distant", (0.2, -0.3, 1.0)),),
        bake_size=256 if quick else 512,
    )
    t0 = time.perf_counter()
    summary = map_mesh(src, store, params, out)
    total = time.perf_counter() - t0
    t0 = time.perf_counter()
    scene = read_asset(out)
    t_read = time.perf_counter() - t0
    rows = [[k, float(v)] for k, v in summary["seconds"].items()]
    rows += [["total (map_mesh)", total], ["read_asset (render/bake reader)", t_read]]
    table = Table(
        title=(
            f"hdt map, layered USD asset: {meshes} meshes, {triangles:,} triangles "
            f"({summary['faces']:,} quads), Z up, cm"
        ),
        columns=["step", "seconds"],
        rows=rows,
        note=(
            f"input written in {t_make:.1f} s (usdc); {summary['wedges']:,} wedges; "
            f"layer {out.stat().st_size / 1e6:.1f} MB (usdc); read back "
            f"{scene.n_triangles:,} triangles"
        ),
    )
    checks = {
        "layered asset has 1M triangles over 100 meshes": quick
        or (triangles >= 1_000_000 and len(summary["meshes"]) == 100),
        "read_asset reads every mapped triangle": scene.n_triangles == triangles,
    }
    return table, checks


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    from pxr import Usd, UsdValidation

    from hdt_pipeline.asset import Light
    from hdt_pipeline.mapping import MapParams, map_mesh
    from hdt_pipeline.mapping.cushion import cushion_mesh, write_obj

    segments = 24 if quick else 160
    report(progress, 0, 4, "map: store")
    store = capture_store(workdir / "weave.hdt", MATERIAL, "coarse", TILE_PX)
    mesh = cushion_mesh(segments=segments)
    mesh_path = workdir / f"cushion{segments}.obj"
    write_obj(mesh_path, mesh)
    report(progress, 1, 4, "map: mapping")
    out = workdir / "cushion.usda"
    params = MapParams(
        unwrap="always",
        camera_pos=(0.35, 0.3, 0.6),
        lights=(Light("distant", (0.3, 0.8, 0.5)),),
        tile_size=0.06,
        bake_size=256 if quick else 512,
    )
    t0 = time.perf_counter()
    summary = map_mesh(mesh_path, store, params, out)
    total = time.perf_counter() - t0
    report(progress, 2, 4, "map: validators")
    t0 = time.perf_counter()
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(out)))
    t_validate = time.perf_counter() - t0
    sec = summary["seconds"]
    steps = Table(
        title=f"hdt map, {summary['faces']:,} triangles, {summary['vertices']:,} vertices",
        columns=["step", "seconds"],
        rows=[[k, float(v)] for k, v in sec.items()] + [["total (map_mesh)", total]],
        note=(
            f"xatlas: {summary['unwrap']['charts']} charts; {summary['wedges']:,} wedges; "
            f"bake {summary['bake']['width']}x{summary['bake']['height']}, "
            f"{summary['bake']['conditions_used']} conditions read; "
            f"validators ({len(validators)}): {t_validate:.2f} s, {len(errors)} errors"
        ),
    )
    report(progress, 3, 4, "map: angle kernel")
    kernel_table, checks = _angle_kernel_table(
        np.random.default_rng(0), 100_000 if quick else 1_000_000
    )
    report(progress, 3, 4, "map: layered USD asset")
    layered_table, layered_checks = _layered_table(quick, workdir, store)
    checks.update(layered_checks)
    checks["mesh has >= 100k triangles"] = quick or summary["faces"] >= 100_000
    checks["asset passes every UsdValidation validator"] = len(errors) == 0
    png = workdir / "map_baked.png"
    px = read_image(out.parent / "cushion.baked.exr")[..., :3]
    shown = to_display(px / max(float(np.percentile(px, 99.5)), 1e-6) * 0.9, LINEAR_REC709)
    write_image(png, shown, "sRGB Encoded Rec.709 (sRGB)", "uint8")
    report(progress, 4, 4, "map: done")
    return BenchResult(
        stage="map", tables=[steps, layered_table, kernel_table], checks=checks, plots=[str(png)]
    )
