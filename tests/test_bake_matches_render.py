"""The baked preview texture is the renderer's estimate: a flat quad seen head-on, pixel
centres on texel centres, the same condition lookup, equal to float tolerance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_render_support import make_store, quad, write_asset

from hdt_pipeline.asset import read_asset
from hdt_pipeline.grids import to_vector
from hdt_pipeline.mapping.bake import bake_texture
from hdt_pipeline.render import RenderParams, render_scene
from hdt_pipeline.store import open_store

SIZE = 24
DISTANCE = 3.0


@pytest.fixture(scope="module")
def head_on(tmp_path_factory):
    """A unit quad (1.5 tiles across) at z = 0 facing +Z, the camera on its axis framing
    it exactly, so that the image's pixel grid is the bake's texel grid; one distant light."""
    d = tmp_path_factory.mktemp("head_on")
    store = make_store(d / "m.hdt", "medium", 16)
    pts, faces, st = quad(tiles=1.5)
    light = to_vector(np.radians(33.0), np.radians(47.0))
    asset = write_asset(
        d / "quad.usda",
        store,
        pts,
        faces,
        st,
        eye=(0.0, 0.0, DISTANCE),
        target=(0.0, 0.0, 0.0),
        vfov_deg=math.degrees(2.0 * math.atan(0.5 / DISTANCE)),
        lights=(("distant", tuple(light), 2.0),),
    )
    return read_asset(asset), open_store(store)


@pytest.mark.parametrize("interp", ["nearest", "idw", "barycentric", "cubic"])
def test_bake_equals_render_texel_by_texel(head_on, interp):
    scene, store = head_on
    baked, info = bake_texture(scene, store, SIZE, interp)
    image, stats = render_scene(scene, store, RenderParams(SIZE, SIZE, interp=interp, samples=1))
    assert (info["width"], info["height"]) == (SIZE, SIZE) and info["coverage"] == 1.0
    assert stats["pixels_covered"] == SIZE * SIZE
    assert info["conditions_used"] == stats["conditions_read"] > 0
    assert baked.min() > 0.05  # lit everywhere: the comparison is not of zeros
    np.testing.assert_allclose(baked, image[..., :3], rtol=2e-6, atol=1e-7)
