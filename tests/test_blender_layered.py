"""Blender imports the layer ``hdt map`` writes over a USD asset as it imports the asset itself.

Each asset and its layer go through ``bpy.ops.wm.usd_import`` (``blender_import_usd.py``
in Blender's own Python); Blender's import of the original asset is the reference:
the same objects under the same parents (only our ``hdt`` root added), the same
faces (quads stay quads) and world-space vertices (metres, Blender's unit
conversion), our material on the targeted faces and the asset's own elsewhere,
and our angle primvars as corner attributes holding the values USD composes.
Assets: the Z-up centimetre scene of ``test_map_layered`` (seatA targeted, seatB
rotated and mirrored keeps its Leather) and, slow, the Mini Car Kit sedan
(``--material`` on its red GeomSubset).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from blender_support import needs_blender
from conftest import run_hdt
from pxr import Usd, UsdGeom
from test_map import make_store
from test_map_layered import CAMERA, RED, SEDAN, zup_cm_scene

from hdt_pipeline.asset import contract
from hdt_pipeline.blender.driver import blender_json

pytestmark = needs_blender
SCRIPT = Path(__file__).parent / "blender_import_usd.py"
ONE = "::merge_parent_xform=0"  # one Blender object per prim (default: an Xform's only mesh merged)
OURS = "hdt"  # the name Blender gives our material /…/hdt/mtl/hdt
FLOAT_PRIMVARS = (
    contract.ST,
    contract.TANGENTS,
    contract.TANGENT_SIGNS,
    contract.theta("View"),
    contract.phi("View"),
    contract.theta("Light0"),
    contract.phi("Light0"),
)


def hdt_map(source: Path, store: Path, out: Path, *options: str) -> Path:
    r = run_hdt("map", source, "--store", store, "--out", out, "--bake-size", "32", *options)
    assert r.returncode == 0, r.stderr
    return out


def spelled(objects: dict) -> list[tuple[str, dict]]:
    """Blender's objects with the USD path their names and parents spell (``.001`` dropped)."""

    def path(name: str) -> str:
        parts = []
        while name is not None:
            parts.append(re.sub(r"\.\d{3}$", "", name))
            name = objects[name]["parent"]
        return "/" + "/".join(reversed(parts))

    return [(path(name), obj) for name, obj in objects.items()]


def by_path(objects: dict) -> dict:
    """:func:`spelled` as a dict: one object per prim (``merge_parent_xform=0``)."""
    keyed = dict(spelled(objects))
    assert len(keyed) == len(objects), "two Blender objects spell the same prim path"
    return keyed


def shapes(objects: dict, root: str) -> list[str]:
    """Every object outside ``root`` as its path, type, world matrix, faces and world vertices."""
    return sorted(
        json.dumps([path, o["type"], o["matrix_world"], o.get("mesh", {}).get("face_vertices"),
                    o.get("mesh", {}).get("world_vertices")])
        for path, o in spelled(objects)
        if not path.startswith(root)
    )  # fmt: skip


def imageable_paths(asset: Path) -> set[str]:
    stage = Usd.Stage.Open(str(asset))
    return {str(p.GetPath()) for p in stage.Traverse() if p.IsA(UsdGeom.Imageable)}


def assert_layer_imports_like_the_asset(original: dict, layered: dict, root: str) -> None:
    """The same objects (and ours under ``root``), parents, faces and world vertices."""
    assert set(layered) - set(original) and all(
        p.startswith(root) for p in set(layered) - set(original)
    )
    assert set(original) <= set(layered)
    for path, ref in original.items():
        got = layered[path]
        assert got["type"] == ref["type"], path
        np.testing.assert_allclose(
            got["matrix_world"], ref["matrix_world"], atol=1e-9, err_msg=path
        )
        if ref["type"] == "MESH":
            assert got["mesh"]["face_vertices"] == ref["mesh"]["face_vertices"], path
            np.testing.assert_allclose(
                got["mesh"]["world_vertices"],
                ref["mesh"]["world_vertices"],
                atol=1e-9,
                err_msg=path,
            )


def assert_corner_values_are_usds(asset: Path, mesh_path: str, blender_mesh: dict) -> None:
    """Our float primvars reach Blender as corner attributes with the composed, flattened values."""
    stage = Usd.Stage.Open(str(asset))
    prim = stage.GetPrimAtPath(mesh_path)
    for name in FLOAT_PRIMVARS:
        assert blender_mesh["attributes"][name][0] == "CORNER", name
        usd = np.asarray(UsdGeom.PrimvarsAPI(prim).GetPrimvar(name).ComputeFlattened(), np.float64)
        got = np.asarray(blender_mesh["values"][name], np.float64)
        np.testing.assert_allclose(got.reshape(usd.shape), usd, atol=1e-7, err_msg=name)


# --------------------------------------------------------------------------- the Z-up cm scene
@pytest.fixture(scope="module")
def seats(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("blender_layered")
    store = make_store(folder / "s.hdt")
    scene = zup_cm_scene(folder / "scene.usda")
    layer = hdt_map(
        scene, store, folder / "out" / "seats.usda", "--prims", "/World/seatA*",
        "--camera-pos", ",".join(map(str, CAMERA)), "--light-dir", "0,0,1",
    )  # fmt: skip
    imported = blender_json(SCRIPT, f"{scene}{ONE}", f"{layer}{ONE}", scene, layer)
    return {"scene": scene, "layer": layer, **imported}


def test_blender_imports_the_layered_scene_with_names_hierarchy_and_geometry_intact(seats):
    scene, layer = seats["scene"], seats["layer"]
    original, layered = by_path(seats[f"{scene}{ONE}"]), by_path(seats[f"{layer}{ONE}"])
    # one object per prim: the names and parents are the asset's prims
    assert set(original) == imageable_paths(scene)
    assert set(layered) == imageable_paths(layer)
    assert_layer_imports_like_the_asset(original, layered, "/World/hdt")
    # Blender's default import (an Xform with one mesh merged into it) agrees too
    assert len(seats[str(scene)]) == 3  # World and the two meshes, named "mesh" and "mesh.001"
    assert shapes(seats[str(scene)], "/World/hdt") == shapes(seats[str(layer)], "/World/hdt")
    stage = Usd.Stage.Open(str(scene))
    for mesh_path in ("/World/seatA/mesh", "/World/seatB/mesh"):
        mesh = layered[mesh_path]["mesh"]
        geom = UsdGeom.Mesh(stage.GetPrimAtPath(mesh_path))
        # quads stay quads, corners in the authored order
        counts = list(geom.GetFaceVertexCountsAttr().Get())
        assert [len(f) for f in mesh["face_vertices"]] == counts == [4] * 16
        assert [i for f in mesh["face_vertices"] for i in f] == list(
            geom.GetFaceVertexIndicesAttr().Get()
        )
        # world positions: USD's (cm, Z up) in metres
        m = np.array(geom.ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
        points = np.asarray(geom.GetPointsAttr().Get(), np.float64) @ m[:3, :3] + m[3, :3]
        np.testing.assert_allclose(mesh["world_vertices"], points * 0.01, atol=1e-6)


def test_our_material_and_attributes_only_on_the_targeted_mesh(seats):
    scene, layer = seats["scene"], seats["layer"]
    original, layered = by_path(seats[f"{scene}{ONE}"]), by_path(seats[f"{layer}{ONE}"])
    seat_a, seat_b = layered["/World/seatA/mesh"]["mesh"], layered["/World/seatB/mesh"]["mesh"]
    assert original["/World/seatA/mesh"]["mesh"]["face_materials"] == [None] * 16
    assert seat_a["face_materials"] == [OURS] * 16
    assert original["/World/seatB/mesh"]["mesh"]["face_materials"] == ["Leather"] * 16
    assert seat_b["face_materials"] == ["Leather"] * 16
    # namespaced primvars keep their names: hdt:st is a second UV map beside the asset's st
    assert seat_a["uv_maps"] == [contract.ST, "st"] and seat_b["uv_maps"] == ["st"]
    assert not any(a.startswith("hdt:") for a in seat_b["attributes"])
    assert_corner_values_are_usds(layer, "/World/seatA/mesh", seat_a)
    # the camera and light we mapped for come in under our root
    assert layered["/World/hdt/scene/camera"]["type"] == "CAMERA"
    assert layered["/World/hdt/scene/light0"]["type"] == "LIGHT"


# --------------------------------------------------------------------------- the sedan
@pytest.fixture(scope="module")
def sedan(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("blender_sedan")
    store = make_store(folder / "s.hdt")
    layer = hdt_map(SEDAN, store, folder / "sedan.usda", "--material", RED)
    imported = blender_json(SCRIPT, f"{SEDAN}{ONE}", f"{layer}{ONE}")
    return {
        "layer": layer,
        "original": imported[f"{SEDAN}{ONE}"],
        "layered": imported[f"{layer}{ONE}"],
    }


@pytest.mark.slow
def test_blender_imports_the_layered_sedan_like_the_sedan(sedan):
    original, layered = by_path(sedan["original"]), by_path(sedan["layered"])
    assert set(original) == imageable_paths(SEDAN)
    assert_layer_imports_like_the_asset(original, layered, "/sedanAsset/hdt")
    # ours on exactly the faces the red subset had; every other face keeps its material
    body = "/sedanAsset/Sedan/geo"
    before = original[body]["mesh"]["face_materials"]
    after = layered[body]["mesh"]["face_materials"]
    red = [m == "redMaterial" for m in before]
    assert sum(red) > 0 and [m == OURS for m in after] == red
    assert [b for b, r in zip(before, red, strict=True) if not r] == [
        a for a, r in zip(after, red, strict=True) if not r
    ]
    assert layered[body]["mesh"]["uv_maps"] == [contract.ST, "map1"]
    assert_corner_values_are_usds(sedan["layer"], body, layered[body]["mesh"])


@pytest.mark.slow
def test_below_horizon_flags_reach_blender(sedan):
    """Written flat (``contract.below_horizon``): Blender 5.0.1's USD cannot flatten indexed
    bool primvars and imported them all False."""
    stage = Usd.Stage.Open(str(sedan["layer"]))
    prim = stage.GetPrimAtPath("/sedanAsset/Sedan/geo")
    mesh = by_path(sedan["layered"])["/sedanAsset/Sedan/geo"]["mesh"]
    for name in (contract.below_horizon("View"), contract.below_horizon("Light0")):
        usd = list(UsdGeom.PrimvarsAPI(prim).GetPrimvar(name).ComputeFlattened())
        assert any(usd)  # the sedan has corners facing away from the camera and the light
        assert mesh["values"][name] == usd, name
