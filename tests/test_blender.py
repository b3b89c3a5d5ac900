"""Blender opens an hdt asset with the add-on and Cycles renders the BTF through hdt_btf.osl.

Blender (the ``bpy`` wheel) runs in its own venv (``make blender-venv``) as a
subprocess. Every render is Cycles on the CPU with OSL, one sample at each
pixel centre, compared with ``hdt render --interp barycentric --angles pixel --samples 1``
(the interpolation the shader implements) of the same camera over the pixels
both cover.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from blender_support import needs_blender
from test_render_support import make_store

from hdt_pipeline.asset import Light
from hdt_pipeline.asset import contract as C
from hdt_pipeline.blender.driver import (
    BLENDER_DIR,
    blender_render,
    compare,
    move_camera,
    run_blender,
)
from hdt_pipeline.mapping import MapParams, map_mesh
from hdt_pipeline.portable import PortableParams, shader_source, write_portable
from hdt_pipeline.render import RenderParams, render

REPO = Path(__file__).resolve().parents[1]
CUSHION = REPO / "examples" / "meshes" / "cushion.obj"
SIZE = 96
#: the issue's bounds: the OSL render against hdt render, the preview's mean against it
MAX_RELATIVE_RMSE = 0.02
MAX_PREVIEW_MEAN_ERROR = 0.05

pytestmark = needs_blender


@pytest.fixture(scope="module")
def packaged(tmp_path_factory) -> tuple[Path, Path]:
    """(asset, package folder): the cushion with a coarse-grid store, packaged for OSL."""
    root = tmp_path_factory.mktemp("blender")
    store = make_store(root / "s.hdt", "coarse", 16)
    asset = root / "cushion.usda"
    params = MapParams(
        camera_pos=(0.0, 0.42, 0.78),
        lights=(Light("distant", (0.45, 0.8, 0.4), 3.0),),
        bake_size=256,
        tile_size=0.8,
    )
    map_mesh(CUSHION, store, params, asset)
    write_portable(asset, root / "osl", PortableParams())
    return asset, root / "osl"


def strip_tangents(asset: Path) -> None:
    """Remove the tangent primvar from an asset layer, in place."""
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(asset))
    mesh = layer.GetPrimAtPath("/Asset/geo/mesh")
    for name in (f"primvars:{C.TANGENTS}", f"primvars:{C.TANGENTS}:indices"):
        if name in mesh.properties:
            mesh.RemoveProperty(mesh.properties[name])
    layer.Save()


def reference(asset: Path, out: Path, angles: str = "pixel") -> Path:
    params = RenderParams(width=SIZE, height=SIZE, interp="barycentric", angles=angles, samples=1)
    render(asset, params, out)
    return out


def test_osl_shader_compiles_with_blenders_oslc(tmp_path):
    script = tmp_path / "compile.py"
    script.write_text(
        "import sys, bpy, _cycles\n"
        "print('COMPILED', _cycles.osl_compile(sys.argv[-2], sys.argv[-1]))\n"
    )
    r = run_blender(script, shader_source(), tmp_path / "hdt_btf.oso")
    assert "COMPILED True" in r.stdout, r.stdout + r.stderr
    assert "shader hdt_btf" in (tmp_path / "hdt_btf.oso").read_text()


@pytest.mark.parametrize("camera", ["asset", "moved"])
def test_cycles_osl_render_matches_hdt_render(packaged, tmp_path, camera):
    asset, folder = packaged
    layer, ref_asset = folder / "asset.usda", asset
    if camera == "moved":  # after mapping: the asset's angle primvars know nothing of it
        eye, target = (0.55, 0.35, 0.55), (0.0, 0.05, 0.0)
        layer = move_camera(layer, folder / "moved.usda", eye, target)
        # hdt render reads the same camera from a layer beside the asset (the reader
        # resolves hdt:store against the root layer's folder)
        ref_asset = move_camera(asset, asset.parent / "moved.usda", eye, target)
    size = ("--width", str(SIZE), "--height", str(SIZE))
    result = blender_render(layer, tmp_path / "blender.exr", *size)
    assert ["INFO", "/Asset/mtl/hdt: Cycles OSL BTF + EEVEE preview"] in result["report"]
    assert "ShaderNodeScript" in result["materials"]["hdt"]
    figures = compare(tmp_path / "blender.exr", reference(ref_asset, tmp_path / "hdt.exr"))
    assert figures["covered"] > 0.98 * figures["covered_either"] > 1000
    assert figures["relative_rmse"] <= MAX_RELATIVE_RMSE, figures


def test_preview_renders_the_bake_at_the_asset_camera(packaged, tmp_path):
    asset, _ = packaged
    result = blender_render(
        asset,
        tmp_path / "preview.exr",
        "--width",
        str(SIZE),
        "--height",
        str(SIZE),
        "--output",
        "preview",
    )
    assert result["report"] == [
        ["INFO", "/Asset/mtl/hdt: preview only (no OSL shader: run `hdt package --target osl`)"]
    ]
    figures = compare(tmp_path / "preview.exr", reference(asset, tmp_path / "hdt.exr", "vertex"))
    for ratio in figures["mean_ratio"]:
        assert abs(ratio - 1.0) <= MAX_PREVIEW_MEAN_ERROR, figures


@pytest.mark.parametrize(
    "damage",
    [
        "texture missing",
        pytest.param("texture mismatched", marks=pytest.mark.slow),
        pytest.param("store missing", marks=pytest.mark.slow),
        pytest.param("no tangents", marks=pytest.mark.slow),
    ],
)
def test_hook_reports_bad_packages_and_keeps_the_preview(packaged, tmp_path, damage):
    asset, folder = packaged
    root = tmp_path / "copy"
    shutil.copytree(asset.parent, root, ignore=shutil.ignore_patterns("moved.usda"))
    pkg = root / folder.name
    if damage == "texture missing":
        (pkg / "light_taps.exr").unlink()
        words = "light_taps.exr: inputs:light_taps_file: texture is missing"
    elif damage == "texture mismatched":
        shutil.copyfile(pkg / "cells.exr", pkg / "atlas.exr")
        words = "inputs:atlas_file: is "
    elif damage == "store missing":
        shutil.rmtree(root / "s.hdt")
        words = "names a store that is not there"
    else:
        strip_tangents(root / asset.name)
        words = f"primvars:{C.TANGENTS}: missing"
    result = blender_render(
        pkg / "asset.usda", tmp_path / "b.exr", "--width", "16", "--height", "16"
    )
    errors = [text for level, text in result["report"] if level == "ERROR"]
    assert len(errors) == 1 and words in errors[0] and "kept the preview" in errors[0], result[
        "report"
    ]
    assert f"Error: hdt_btf: {errors[0]}" in result["log"]  # Blender's own report
    assert "ShaderNodeScript" not in result["materials"]["hdt"]
    assert result["materials"]["hdt"].count("ShaderNodeOutputMaterial") == 1


def test_install_script_enables_the_addon(tmp_path):
    r = run_blender(BLENDER_DIR / "install.py", "--scripts-dir", tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / "addons" / "hdt_btf" / "__init__.py").is_file()
    assert "hdt_btf enabled" in r.stdout


@pytest.mark.slow
def test_demo_asset_in_blender_matches_hdt_render(tmp_path):
    """The demo asset (``hdt demo``), at its camera and at one moved after mapping."""
    from hdt_pipeline.pipeline.demo import run_demo

    asset = Path(run_demo(tmp_path / "demo")["out"]) / "asset.usda"
    folder = tmp_path / "osl"
    write_portable(asset, folder, PortableParams())
    eye, target = (0.8, 0.45, 0.3), (0.0, 0.05, 0.0)
    pairs = [
        (folder / "asset.usda", asset),
        (
            move_camera(folder / "asset.usda", folder / "moved.usda", eye, target),
            move_camera(asset, asset.parent / "moved.usda", eye, target),
        ),
    ]
    for k, (layer, ref_asset) in enumerate(pairs):
        blender_render(layer, tmp_path / f"b{k}.exr", "--width", "256", "--height", "256")
        params = RenderParams(
            width=256, height=256, interp="barycentric", angles="pixel", samples=1
        )
        render(ref_asset, params, tmp_path / f"h{k}.exr")
        figures = compare(tmp_path / f"b{k}.exr", tmp_path / f"h{k}.exr")
        assert figures["relative_rmse"] <= MAX_RELATIVE_RMSE, figures
