"""Golden images: small scenes through the real pipeline (oracle capture -> store ->
``hdt map`` -> ``hdt render``) compared with the references in ``tests/golden/``.

Tiers as OpenImageIO's ``idiff`` has them: a pixel *fails* when a channel differs
by more than ``FAIL``; the test fails when more than ``FAIL_FRACTION`` of the
pixels fail or any channel differs by more than ``HARD_FAIL``. Run
``pytest tests/test_render_golden.py --regen-golden`` to rewrite the references
(and their PNG previews) on purpose; see ``tests/golden/README.md``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_render_support import drape_obj

from benchmarks.render import uv_sphere, write_obj
from hdt_pipeline.asset import Light
from hdt_pipeline.capture import capture_store
from hdt_pipeline.colour_names import LINEAR_REC709
from hdt_pipeline.images import read_image, write_image
from hdt_pipeline.mapping import MapParams, map_mesh
from hdt_pipeline.render import RenderParams, render

GOLDEN = Path(__file__).resolve().parent / "golden"
REPO = Path(__file__).resolve().parents[1]
SIZE = 96
FAIL = 0.01
FAIL_FRACTION = 0.01
HARD_FAIL = 0.1


def sphere_obj(folder: Path) -> Path:
    return write_obj(folder / "sphere.obj", *uv_sphere(24, 48, 2.0))


#: name -> (mesh builder, map parameters, render parameters)
SCENES = {
    "sphere": (
        sphere_obj,
        MapParams(
            camera_pos=(0.0, 0.8, 3.2),
            fov=40.0,
            bake_size=16,
            lights=(Light("distant", (1.0, 1.0, 1.0)),),
        ),
        RenderParams(SIZE, SIZE),
    ),
    "drape": (
        lambda d: drape_obj(d / "drape.obj"),
        MapParams(
            camera_pos=(0.0, 1.7, 2.2),
            camera_target=(0.0, 0.1, 0.0),
            fov=45.0,
            bake_size=16,
            lights=(Light("distant", (0.6, 1.0, 0.3)), Light("sphere", (-1.5, 1.2, 1.0), 1.5)),
        ),
        RenderParams(SIZE, SIZE, interp="idw"),
    ),
    "cushion": (
        lambda d: REPO / "examples" / "meshes" / "cushion.obj",
        MapParams(
            camera_pos=(0.5, 0.45, 0.9),
            camera_target=(0.0, 0.0, 0.0),
            fov=40.0,
            bake_size=16,
            lights=(Light("distant", (-0.4, 1.0, 0.8)),),
        ),
        RenderParams(SIZE, SIZE, angles="pixel"),
    ),
}


@pytest.fixture(scope="module")
def golden_store(tmp_path_factory):
    """The oracle's towel on the coarse grid (361 conditions, 32 px)."""
    return capture_store(tmp_path_factory.mktemp("golden") / "towel.hdt", "towel", "coarse", 32)


def compare(image: np.ndarray, reference: np.ndarray) -> dict:
    """idiff-style statistics of two (H, W, C) images."""
    diff = np.abs(image - reference).max(axis=-1)
    return {"max": float(diff.max()), "failing": float(np.mean(diff > FAIL))}


@pytest.mark.parametrize("name", list(SCENES))
def test_golden_scene(name, golden_store, tmp_path, request):
    build, map_params, render_params = SCENES[name]
    asset = tmp_path / f"{name}.usda"
    map_mesh(build(tmp_path), golden_store, map_params, asset)
    out = tmp_path / f"{name}.exr"
    summary = render(asset, render_params, out, tmp_path / f"{name}.png")
    image = read_image(out)
    assert summary["pixels_covered"] > 0.15 * SIZE * SIZE
    assert summary["conditions_read"] < summary["conditions_total"]
    reference = GOLDEN / f"{name}.exr"
    if request.config.getoption("--regen-golden"):
        write_image(reference, image, LINEAR_REC709, "float")
        (GOLDEN / f"{name}.png").write_bytes((tmp_path / f"{name}.png").read_bytes())
        return
    assert reference.is_file(), f"no golden image {reference.name}: run with --regen-golden"
    stats = compare(image, read_image(reference))
    assert stats["max"] <= HARD_FAIL and stats["failing"] <= FAIL_FRACTION, stats


def test_compare_tiers_catch_a_changed_image():
    ref = np.zeros((10, 10, 4), np.float32)
    small = ref + 0.005
    assert compare(small, ref) == {"max": pytest.approx(0.005), "failing": 0.0}
    spot = ref.copy()
    spot[:2, :] = 0.05  # 20 % of the pixels over FAIL
    assert compare(spot, ref)["failing"] == pytest.approx(0.2)
