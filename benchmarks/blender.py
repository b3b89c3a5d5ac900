"""Benchmark of the portable package in a production renderer: Blender Cycles + hdt_btf.osl.

Asset
    The demo (``hdt demo``: the towel on the medium grid, 3,025 conditions, a
    512 tile, the cushion, one distant light); ``--quick``: the towel on the
    coarse grid at 32 px, no synthesis, the same cushion, camera and light.

Measured
    ``hdt package --target osl`` (time, package size against the full store,
    conditions held); the direction maps' weight error against the lookup at
    several map sizes (L1 over the set's vertices, 200k random directions);
    Blender (the ``bpy`` wheel, a subprocess) importing the package layer with
    the add-on and rendering Cycles CPU + OSL at one centred sample per pixel,
    against ``hdt render --interp barycentric --angles pixel --samples 1`` of the same
    camera (the asset's, and one moved after mapping): relative RMSE over the
    covered pixels, and the times; the preview network rendered in Cycles
    against ``hdt render --interp barycentric --angles vertex --samples 1`` at the
    asset's camera: mean ratio.
    Writes ``blender_vs_hdt.png``: Blender | hdt render | |difference| x 10, a row per camera.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from hdt_pipeline.errors import NotImplementedStage
from hdt_pipeline.images import read_image, write_image
from hdt_pipeline.progress import ProgressFn, report

from . import BenchResult, Table

MOVED_EYE, MOVED_TARGET = (0.8, 0.45, 0.3), (0.0, 0.05, 0.0)
MAP_SIZES = (64, 128, 256, 512)


def _asset(quick: bool, workdir: Path) -> Path:
    if not quick:
        from hdt_pipeline.pipeline.demo import run_demo

        return Path(run_demo(workdir / "demo")["out"]) / "asset.usda"
    from hdt_pipeline.asset import Light
    from hdt_pipeline.capture import capture_store
    from hdt_pipeline.mapping import MapParams, map_mesh
    from hdt_pipeline.pipeline.demo import examples_dir

    store = capture_store(workdir / "towel.hdt", "towel", "coarse", 32)
    params = MapParams(
        camera_pos=(0.0, 0.42, 0.78),
        lights=(Light("distant", (0.45, 0.8, 0.4), 4.0),),
        tile_size=0.8,
        bake_size=512,
    )
    out = workdir / "asset.usda"
    map_mesh(examples_dir() / "meshes" / "cushion.obj", store, params, out)
    return out


def _display(path: Path, colorspace: str) -> np.ndarray:
    from hdt_pipeline.colour import to_display

    px = read_image(path)
    return to_display(np.ascontiguousarray(px[..., :3]), colorspace) * px[..., 3:4]


def _picture(pairs: list[tuple[Path, Path]], colorspace: str, out: Path) -> None:
    """One row per (Blender, hdt render) pair: both through the display, |difference| x 10."""
    rows = []
    for blender, hdt in pairs:
        a, b = read_image(blender)[..., :3], read_image(hdt)[..., :3]
        diff = np.clip(np.abs(a - b).mean(axis=-1, keepdims=True) * 10.0, 0.0, 1.0)
        shown = [_display(blender, colorspace), _display(hdt, colorspace), np.repeat(diff, 3, -1)]
        rows.append(np.concatenate(shown, axis=1))
    write_image(out, np.concatenate(rows, axis=0), "sRGB Encoded Rec.709 (sRGB)", "uint8")


def _map_errors(store_path: Path) -> Table:
    from hdt_pipeline.lookup.conditions import build_interpolation
    from hdt_pipeline.portable.lookup_maps import direction_map, map_error
    from hdt_pipeline.store import open_store

    method = build_interpolation("barycentric", open_store(store_path).conditions)
    rng = np.random.default_rng(0)
    v = rng.normal(size=(200_000, 3))
    v[:, 2] = np.abs(v[:, 2])
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    rows = []
    for n in MAP_SIZES:
        e = map_error(method.lights, direction_map(method.lights, n), v)
        rows.append([n, e["mean"], e["p99"], e["max"], e["fraction_over_1e-3"]])
    return Table(
        "lookup map: weight error against the lookup (light set)",
        ["map size", "mean L1", "p99 L1", "max L1", "share > 1e-3"],
        rows,
        "L1 distance of the blend weights over the set's directions (0 same, 2 disjoint)",
    )


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    from hdt_pipeline.blender.driver import blender_render, compare, move_camera, why_not
    from hdt_pipeline.portable import PortableParams, write_portable
    from hdt_pipeline.render import RenderParams, render

    reason = why_not()
    if reason:
        raise NotImplementedStage(f"bench blender: {reason}")
    size = 128 if quick else 512
    report(progress, 0, 4, "asset")
    asset = _asset(quick, workdir)
    report(progress, 1, 4, "package")
    t0 = time.perf_counter()
    pkg = write_portable(asset, workdir / "osl", PortableParams())
    package_s = time.perf_counter() - t0
    layer = workdir / "osl" / "asset.usda"
    views = {
        "asset camera": (layer, asset),
        "moved camera": (
            move_camera(layer, workdir / "osl" / "moved.usda", MOVED_EYE, MOVED_TARGET),
            move_camera(asset, asset.parent / "moved.usda", MOVED_EYE, MOVED_TARGET),
        ),
    }
    res = ("--width", str(size), "--height", str(size))
    rows, checks = [], {}
    report(progress, 2, 4, "blender")
    for name, (blender_layer, ref_asset) in views.items():
        key = name.split()[0]
        out_b, out_h = workdir / f"blender_{key}.exr", workdir / f"hdt_{key}.exr"
        t0 = time.perf_counter()
        result = blender_render(blender_layer, out_b, *res)
        wall = time.perf_counter() - t0
        params = RenderParams(
            width=size, height=size, interp="barycentric", angles="pixel", samples=1
        )
        hdt = render(ref_asset, params, out_h)
        fig = compare(out_b, out_h)
        sec = result["seconds"]
        rows.append(
            [name, fig["relative_rmse"], sec["import"], sec["render"], wall, hdt["seconds_total"]]
        )
        checks[f"{key}: relative RMSE <= 2 %"] = fig["relative_rmse"] <= 0.02
    pairs = [(workdir / f"blender_{k}.exr", workdir / f"hdt_{k}.exr") for k in ("asset", "moved")]
    _picture(pairs, pkg["colorspace"], workdir / "blender_vs_hdt.png")
    report(progress, 3, 4, "preview")
    out_p, out_v = workdir / "preview.exr", workdir / "hdt_vertex.exr"
    blender_render(asset, out_p, *res, "--output", "preview")
    vertex = RenderParams(width=size, height=size, interp="barycentric", angles="vertex", samples=1)
    render(asset, vertex, out_v)
    prev = compare(out_p, out_v)
    checks["preview mean within 5 %"] = all(abs(r - 1) <= 0.05 for r in prev["mean_ratio"])
    report(progress, 4, 4, "done")
    return BenchResult(
        "blender",
        [
            Table(
                f"Cycles OSL ({size}x{size}, 1 centred sample) against hdt render"
                " --interp barycentric --angles pixel --samples 1",
                [
                    "camera",
                    "relative RMSE",
                    "import s",
                    "render s",
                    "Blender process s",
                    "hdt render s",
                ],
                rows,
                "import = USD import with the add-on's hook; render = Cycles CPU, OSL",
            ),
            Table(
                "package",
                [
                    "seconds",
                    "package MB",
                    "store MB",
                    "conditions held",
                    "of",
                    "light dirs held",
                    "of",
                ],
                [
                    [
                        round(package_s, 2),
                        pkg["bytes"] / 1e6,
                        pkg["store_bytes"] / 1e6,
                        pkg["conditions_held"],
                        pkg["conditions_total"],
                        pkg["light_directions_held"],
                        pkg["light_directions_total"],
                    ]
                ],
            ),
            Table(
                "preview (the bake as emission) in Cycles against hdt render"
                " --interp barycentric --angles vertex --samples 1",
                ["mean ratio R", "G", "B", "relative RMSE"],
                [[*prev["mean_ratio"], prev["relative_rmse"]]],
                "the bake is a texture at the asset camera: the mean is the check, per-pixel "
                "differences are texture resampling",
            ),
            _map_errors(pkg_store(workdir / "osl")),
        ],
        checks,
        ["blender_vs_hdt.png"],
    )


def pkg_store(folder: Path) -> Path:
    """The store a package was made from (the manifest's path, relative to the package)."""
    import json

    doc = json.loads((folder / "manifest.json").read_text())
    return (folder / doc["store"]).resolve()
