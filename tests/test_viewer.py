"""The browser viewer (`hdt view`): the page's data, bad input, and the page in headless Chromium.

The browser tests load the page in Debian's Chromium with software WebGL
(SwiftShader, :mod:`hdt_pipeline.viewer.chromium`): no console error, a
screenshot at the asset's camera and light equal to ``hdt render --interp
barycentric --angles pixel`` within 3 % relative RMSE over covered pixels,
dragging (with and without shift) changes the image, the inspector names a
held condition.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from test_render_support import make_store

from hdt_pipeline.analysis import AnalysisParams, analyze
from hdt_pipeline.asset import Light
from hdt_pipeline.images import read_image
from hdt_pipeline.lookup.conditions import build_interpolation
from hdt_pipeline.mapping import MapParams, map_mesh
from hdt_pipeline.store import open_store
from hdt_pipeline.synthesis import SynthesisParams, synthesize
from hdt_pipeline.viewer import ViewParams, write_viewer
from hdt_pipeline.viewer.chromium import Browser, canvas_linear, chromium_path, relative_rmse
from hdt_pipeline.viewer.data import held_lights, viewer_data

REPO = Path(__file__).resolve().parents[1]
CUSHION = REPO / "examples" / "meshes" / "cushion.obj"
SIZE = 192
#: exposure (stops) of the comparison: the brightest pixels stay below 1
STOPS = -2.0

#: outside CI a machine without Chromium skips the browser tests; CI (`make test` installs it) never
needs_browser = pytest.mark.skipif(
    chromium_path() is None and not os.environ.get("CI"), reason="chromium missing: make browser"
)


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    """A coarse-grid analytic store (361 conditions) with an analysis and a synthesis."""
    path = make_store(tmp_path_factory.mktemp("store") / "s.hdt", "coarse", 16)
    analyze(path, AnalysisParams(keep=60, features=4, refine=0))
    synthesize(path, SynthesisParams(width=24, height=24, method="pixel"), "tile")
    return path


@pytest.fixture(scope="module")
def asset(store, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("asset") / "cushion.usda"
    params = MapParams(
        camera_pos=(0.0, 0.42, 0.78),
        lights=(Light("distant", (0.45, 0.8, 0.4), 3.0),),
        bake_size=64,
        tile_size=0.8,
        synthesis="tile",
    )
    map_mesh(CUSHION, store, params, out)
    return out


@pytest.fixture(scope="module")
def page(asset, tmp_path_factory) -> Path:
    """The asset's page holding every condition (the reference needs them all)."""
    out = tmp_path_factory.mktemp("page") / "view.html"
    write_viewer(asset, out, ViewParams(budget=361, width=SIZE, height=SIZE))
    return out


@pytest.fixture(scope="module")
def budget_page(asset, tmp_path_factory) -> Path:
    """The asset's page at a budget of 5 of the 19 light directions (every view of each)."""
    out = tmp_path_factory.mktemp("budget") / "view.html"
    write_viewer(asset, out, ViewParams(budget=19 * 5, width=SIZE, height=SIZE))
    return out


# --------------------------------------------------------------------------- data
def test_budget_holds_whole_light_directions_ranked_by_the_kept_set(store):
    s = open_store(store)
    full = build_interpolation("barycentric", s.conditions)
    held, budget = held_lights(s, full, None)
    assert budget == 60 and held.size == 60 // 19
    all_held, _ = held_lights(s, full, 10_000)
    assert all_held.size == 19
    data = viewer_data(s, "tile", 19 * 5, 32)
    meta = data.meta
    assert meta["conditions_held"] == 95 and len(meta["light_directions"]) == 5
    assert len(meta["dropped_light_directions"]) == 14
    # every (view, light) pair of the held set has its atlas cell, each cell once
    cells = data.arrays["cells"][..., 0]
    assert sorted(cells.ravel().astype(int).tolist()) == list(range(95))
    layers, h, w, _ = data.arrays["atlas"].shape
    assert layers * (h // 16) * (w // 16) >= 95


def test_page_is_self_contained(page):
    html = page.read_text()
    assert "http://" not in html and "https://" not in html
    assert "<script src" not in html


def test_bad_inputs_exit_2_with_one_line(store, asset, hdt, tmp_path):
    from pxr import Sdf

    bare = make_store(tmp_path / "bare.hdt", "coarse", 8)
    no_synth = make_store(tmp_path / "nosynth.hdt", "coarse", 8)
    analyze(no_synth, AnalysisParams(keep=20, features=2, refine=0))
    no_store = tmp_path / "no_store.usda"
    layer = Sdf.Layer.CreateNew(str(no_store))
    layer.TransferContent(Sdf.Layer.FindOrOpen(str(asset)))
    layer.GetAttributeAtPath("/Asset/mtl/hdt.hdt:store").default = Sdf.AssetPath("./gone.hdt")
    layer.Save()
    cases = (
        ((bare,), str(bare), "analysis"),
        ((no_synth,), str(no_synth), "synthesis"),
        ((no_store,), str(no_store), "hdt:store"),
        ((store, "--budget", "18"), "--budget", "budget"),
    )
    for args, file, field in cases:
        out = tmp_path / "v.html"
        r = hdt("view", *args, "--out", out)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and file in lines[0] and field in lines[0], r.stderr
        assert not out.exists()
        assert not list(tmp_path.glob("*.tmp*"))


# --------------------------------------------------------------------------- browser
@needs_browser
def test_page_equals_the_reference_render(asset, page, hdt, tmp_path):
    ref_exr = tmp_path / "ref.exr"
    r = hdt(
        "render", asset, "--out", ref_exr, "--width", SIZE, "--height", SIZE,
        "--interp", "barycentric", "--angles", "pixel", "--samples", "1",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    ref = read_image(ref_exr).astype(np.float64)
    with Browser(SIZE + 64, SIZE + 300) as b:
        b.open(page)
        b.evaluate(f"hdt.setExposure({STOPS})")
        got = canvas_linear(b)
        assert b.errors() == []
    covered = ref[..., 3] > 0
    want = np.clip(ref[..., :3] * 2.0**STOPS, 0.0, 1.0)
    assert want[covered].max() < 1.0  # nothing clipped: the comparison sees every value
    rel = relative_rmse(got, want, covered)
    assert rel < 0.03, rel


@needs_browser
def test_dragging_moves_camera_and_light_and_the_inspector_names_a_condition(page, budget_page):
    with Browser(SIZE + 64, SIZE + 300) as b:
        b.open(page)
        r = b.evaluate(
            "(() => { const r = document.getElementById('view').getBoundingClientRect();"
            " return [r.left, r.top]; })()"
        )
        x0, y0 = int(r[0]) + SIZE // 2, int(r[1]) + SIZE // 2
        shots = [canvas_linear(b)]
        cam = b.evaluate("JSON.stringify(hdt.state.cam.pos)")
        b.drag((x0, y0), (x0 + 40, y0 + 10))
        b.evaluate("new Promise((ok) => requestAnimationFrame(() => requestAnimationFrame(ok)))")
        shots.append(canvas_linear(b))
        assert b.evaluate("JSON.stringify(hdt.state.cam.pos)") != cam
        light = b.evaluate("JSON.stringify(hdt.state.lights[0].vector)")
        b.drag((x0, y0), (x0 - 30, y0 + 20), shift=True)
        b.evaluate("new Promise((ok) => requestAnimationFrame(() => requestAnimationFrame(ok)))")
        shots.append(canvas_linear(b))
        assert b.evaluate("JSON.stringify(hdt.state.lights[0].vector)") != light
        assert np.abs(shots[1] - shots[0]).mean() > 1e-3
        assert np.abs(shots[2] - shots[1]).mean() > 1e-3
        info = b.evaluate(f"hdt.inspect({SIZE // 2}, {SIZE // 2})")
        assert 0 <= info["row"] < 361 and len(info["view"]) == 2
        for shape in ("sphere", "plane"):
            b.evaluate(f"hdt.select({json.dumps(shape)})")
            assert np.abs(canvas_linear(b) - 0.01).max() > 0.05  # something drawn
        assert b.errors() == []
        # a budget page says what it holds and names every light direction it dropped
        b.open(budget_page)
        held = b.evaluate("document.getElementById('held').textContent")
        assert held.startswith("95 of 361 conditions held (budget 95): 19 view x 5 light"), held
        dropped = held.split("14 light directions dropped: ")[1]
        assert dropped.count("(") == 14, held
        # the exemplar and the synthesized tile are different pictures on the surface
        tile = canvas_linear(b)
        b.evaluate("hdt.setTile('exemplar')")
        assert np.abs(canvas_linear(b) - tile).mean() > 1e-3
        b.evaluate("hdt.setTile('synthesized')")
        np.testing.assert_array_equal(canvas_linear(b), tile)
        assert b.errors() == []
