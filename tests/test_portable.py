"""The portable BTF package (`hdt package --target osl`): lookup maps, atlas, manifest, bad input.

The package is checked without a renderer here: :func:`shade_package` evaluates
it in numpy exactly as ``hdt_btf.osl`` does (nearest map texel, affine weights,
cells, source map, bilinear atlas texels) and must give what the toolkit's own
lookup gives (:func:`hdt_pipeline.lookup.shading.evaluate`). The shader itself
runs in Blender in ``tests/test_blender.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from test_render_support import make_store

from hdt_pipeline.asset import Light, read_asset
from hdt_pipeline.errors import InputError
from hdt_pipeline.grids import grid
from hdt_pipeline.images import read_image
from hdt_pipeline.lookup.conditions import build_interpolation
from hdt_pipeline.lookup.shading import evaluate, shading_inputs
from hdt_pipeline.mapping import MapParams, map_mesh
from hdt_pipeline.portable import PortableParams, read_manifest, write_portable
from hdt_pipeline.portable.atlas import lattice
from hdt_pipeline.portable.lookup_maps import direction_map, map_error, sample_map
from hdt_pipeline.store import open_store
from hdt_pipeline.tiles import source_map

REPO = Path(__file__).resolve().parents[1]
CUSHION = REPO / "examples" / "meshes" / "cushion.obj"
MAP_SIZE = 128


def random_hemisphere(rng, m: int) -> np.ndarray:
    v = rng.normal(size=(m, 3))
    v[:, 2] = np.abs(v[:, 2])
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def asset(tmp_path_factory) -> Path:
    """The cushion mapped with a coarse-grid analytic store (one distant light)."""
    store = make_store(tmp_path_factory.mktemp("store") / "s.hdt", "coarse", 16)
    out = tmp_path_factory.mktemp("asset") / "cushion.usda"
    params = MapParams(
        camera_pos=(0.0, 0.42, 0.78),
        lights=(Light("distant", (0.45, 0.8, 0.4), 3.0),),
        bake_size=64,
        tile_size=0.8,
    )
    map_mesh(CUSHION, store, params, out)
    return out


@pytest.fixture(scope="module")
def package(asset, tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("pkg") / "osl"
    return out, write_portable(asset, out, PortableParams(map_size=MAP_SIZE))


# --------------------------------------------------------------------------- lookup maps
def test_direction_map_gives_the_lookups_weights(rng):
    method = build_interpolation("barycentric", grid("medium").conditions)
    queries = random_hemisphere(rng, 50_000)
    errors = {
        n: map_error(method.views, direction_map(method.views, n), queries) for n in (64, 256)
    }
    # exact but for texels straddling a triangle edge, whose share halves with each doubling
    assert errors[256]["mean"] < 1e-3
    assert errors[256]["fraction_over_1e-3"] < 0.03
    assert errors[256]["mean"] < errors[64]["mean"] / 3


def test_direction_map_is_exact_inside_a_triangle():
    method = build_interpolation("barycentric", grid("coarse").conditions)
    dmap = direction_map(method.views, 64)
    # directions near the centroid of every triangle: far from any edge
    tri = method.views
    xy = tri.vertices[tri.simplices].mean(axis=1)
    theta = np.hypot(xy[:, 0], xy[:, 1])
    v = np.stack(
        [np.sin(theta) * xy[:, 0] / theta, np.sin(theta) * xy[:, 1] / theta, np.cos(theta)], 1
    )
    ref_i, ref_w = tri.locate(v)
    got_i, got_w = sample_map(dmap, v)
    assert np.array_equal(np.sort(got_i, axis=1), np.sort(ref_i, axis=1))
    order_r, order_g = np.argsort(ref_i, axis=1), np.argsort(got_i, axis=1)
    np.testing.assert_allclose(
        np.take_along_axis(got_w, order_g, 1), np.take_along_axis(ref_w, order_r, 1), atol=1e-6
    )


# --------------------------------------------------------------------------- the package
def read_map(folder: Path, doc: dict, name: str) -> np.ndarray:
    parts = [
        read_image(folder / doc["files"][f"{name}_{p}"]) for p in ("taps", "weights", "slopes")
    ]
    return np.concatenate(parts, axis=-1)


def shade_package(folder: Path, doc: dict, st, view, light, scale) -> np.ndarray:
    """What hdt_btf.osl computes, in numpy: (m, 3) from st (m, 2), view (m, 3), light (m, L, 3)."""
    atlas = read_image(folder / doc["files"]["atlas"])
    smap = np.rint(read_image(folder / doc["files"]["source_map"])[..., :2]).astype(int)
    cell_px = read_image(folder / doc["files"]["cells"])
    cells, cosines = np.rint(cell_px[..., 0]).astype(int), cell_px[..., 1]
    factored = doc["cosine_factored"]
    vmap, lmap = read_map(folder, doc, "view"), read_map(folder, doc, "light")
    h, w, cols = doc["exemplar"]["height"], doc["exemplar"]["width"], doc["atlas"]["columns"]
    ho, wo = smap.shape[:2]
    u = (st[:, 0] - np.floor(st[:, 0])) * wo - 0.5
    v = (1.0 - (st[:, 1] - np.floor(st[:, 1]))) * ho - 0.5
    c0, r0 = np.floor(u), np.floor(v)
    fx, fy = u - c0, v - r0
    ca, ra = c0.astype(int) % wo, r0.astype(int) % ho
    cb, rb = (ca + 1) % wo, (ra + 1) % ho
    corners = [(ra, ca, (1 - fy) * (1 - fx)), (ra, cb, (1 - fy) * fx)]
    corners += [(rb, ca, fy * (1 - fx)), (rb, cb, fy * fx)]
    vt, vw = sample_map(vmap, view)
    out = np.zeros((st.shape[0], 3))
    for li in range(light.shape[1]):
        lt, lw = sample_map(lmap, light[:, li])
        val = np.zeros((st.shape[0], 3))
        for a in range(3):
            for b in range(3):
                wk = vw[:, a] * lw[:, b]
                cell = cells[vt[:, a], lt[:, b]]
                ok = (wk > 0) & (cell >= 0)
                base_r, base_c = (cell // cols) * h, (cell % cols) * w
                tap = np.zeros((st.shape[0], 3))
                for rr, cc, bw in corners:
                    src = smap[rr, cc]
                    tap += bw[:, None] * atlas[base_r + src[:, 0], base_c + src[:, 1]]
                if factored:
                    tap /= np.maximum(cosines[vt[:, a], lt[:, b]], 1e-6)[:, None]
                val += np.where(ok, wk, 0.0)[:, None] * tap
        if factored:
            val *= np.maximum(light[:, li, 2:3], 0.0)
        out += val * scale[:, li]
    return out


def test_package_reproduces_the_lookup(asset, package, rng):
    folder, summary = package
    doc = read_manifest(folder)
    scene = read_asset(asset, angles=False)
    store = open_store(scene.material.store)
    face = rng.integers(0, scene.n_triangles, 4000)
    bary = rng.dirichlet(np.ones(3), 4000)
    sh = shading_inputs(scene, face, bary, "pixel", 3)
    method = build_interpolation("barycentric", store.conditions)
    smap = source_map(store, scene.material.synthesis)
    ref, _ = evaluate(store, smap, method, sh.st, sh.view, sh.light, sh.scale)
    got = shade_package(folder, doc, sh.st, sh.view, sh.light, sh.scale)
    lit = ref.sum(axis=1) > 0
    assert lit.mean() > 0.5
    rel = np.sqrt(np.mean((got - ref) ** 2)) / np.sqrt(np.mean(ref**2))
    assert rel < 2e-3
    assert summary["conditions_held"] < summary["conditions_total"]


def test_package_holds_every_view_and_the_touched_lights(package):
    folder, summary = package
    doc = json.loads((folder / "manifest.json").read_text())
    n_views, held = len(doc["view_directions"]), doc["light_directions_held"]
    assert summary["conditions_held"] == doc["atlas"]["cells"] == n_views * len(held)
    assert 0 < len(held) < len(doc["light_directions"])
    # the light directions of the cushion's upper side are held, straight up among them
    theta = {i: doc["light_directions"][i][0] for i in held}
    assert min(theta.values()) == 0.0
    assert lattice(2).shape == (6, 3)


def test_textures_are_tiled_mipmapped_and_tagged(package):
    from hdt_pipeline.colour import interop_id

    folder, summary = package
    doc = read_manifest(folder)
    for key in ("atlas", "cells", "view_taps"):
        inp = oiio.ImageInput.open(str(folder / doc["files"][key]))
        spec = inp.spec()
        levels = 0
        while inp.seek_subimage(0, levels):
            levels += 1
        inp.close()
        assert spec.tile_width == 64 and levels > 1
        space = spec.get_string_attribute("oiio:ColorSpace")
        assert space == (interop_id(summary["colorspace"]) if key == "atlas" else "data")


def test_usd_layer_adds_the_osl_shader_beside_the_preview(package):
    from pxr import Usd, UsdShade

    folder, _ = package
    stage = Usd.Stage.Open(str(folder / "asset.usda"))
    mat = UsdShade.Material(stage.GetPrimAtPath("/Asset/mtl/hdt"))
    osl = mat.GetSurfaceOutput("osl").GetConnectedSource()[0]
    assert osl.GetPrim().GetName() == "btf"
    shader = UsdShade.Shader(osl.GetPrim())
    assert shader.GetSourceAsset("osl").resolvedPath.endswith("hdt_btf.osl")
    assert mat.GetSurfaceOutput().GetConnectedSource()[0].GetPrim().GetName() == "preview"
    assert stage.GetMetadata("metersPerUnit") == 1.0


def test_package_is_deterministic(asset, package, tmp_path):
    folder, _ = package
    again = tmp_path / "again"
    write_portable(asset, again, PortableParams(map_size=MAP_SIZE))
    for name in sorted(p.name for p in folder.iterdir() if p.suffix != ".usda"):
        assert (folder / name).read_bytes() == (again / name).read_bytes(), name


# --------------------------------------------------------------------------- bad input
def test_manifest_check_names_a_missing_or_mismatched_texture(package, tmp_path):
    import shutil

    folder, _ = package
    broken = tmp_path / "broken"
    shutil.copytree(folder, broken)
    (broken / "cells.exr").unlink()
    with pytest.raises(InputError, match=r"cells\.exr is missing"):
        read_manifest(broken)
    shutil.copyfile(broken / "view_taps.exr", broken / "cells.exr")
    with pytest.raises(InputError, match="the manifest says"):
        read_manifest(broken)


def test_cli_bad_inputs_exit_2_with_one_line(asset, hdt, tmp_path):
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(asset))
    no_tangents = asset.parent / "no_tangents.usda"
    copy = Sdf.Layer.CreateNew(str(no_tangents))
    copy.TransferContent(layer)
    mesh = copy.GetPrimAtPath("/Asset/geo/mesh")
    for name in ("primvars:tangents", "primvars:tangents:indices"):
        if name in mesh.properties:
            mesh.RemoveProperty(mesh.properties[name])
    copy.Save()
    no_store = asset.parent / "no_store.usda"
    copy = Sdf.Layer.CreateNew(str(no_store))
    copy.TransferContent(layer)
    copy.GetAttributeAtPath("/Asset/mtl/hdt.hdt:store").default = Sdf.AssetPath("./gone.hdt")
    copy.Save()
    for bad, words in ((no_tangents, "tangents"), (no_store, "hdt:store")):
        out = tmp_path / bad.stem
        r = hdt("package", bad, "--target", "osl", "--out", out)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and str(bad) in lines[0] and words in lines[0], r.stderr
        assert not out.exists()


def test_cli_usdz_target_still_works(asset, hdt, tmp_path):
    r = hdt("package", asset, "--out", tmp_path / "a.usdz", "--json")
    assert r.returncode == 0, r.stderr
    assert "cushion.baked.exr" in json.loads(r.stdout)["files"]
