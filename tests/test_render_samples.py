"""Supersampling of ``hdt render``: ``samples`` N = s x s sub-pixel centres per pixel,
box-filtered, is the render at s times the resolution averaged over s x s blocks."""

from __future__ import annotations

import numpy as np
import pytest
from test_render_support import make_store, quad, write_asset

from hdt_pipeline.asset import read_asset
from hdt_pipeline.errors import ParameterError
from hdt_pipeline.render import RenderParams, render_scene
from hdt_pipeline.store import open_store

SIZE = 24


@pytest.fixture(scope="module")
def minified(tmp_path_factory):
    """A quad carrying 6 x 6 tiles of a 16 px texture, turned off the view axis and
    smaller than the frame: the texture is minified and the quad has silhouettes."""
    d = tmp_path_factory.mktemp("samples")
    store = make_store(d / "m.hdt", "coarse", 16)
    pts, faces, st = quad(tiles=6.0)
    asset = write_asset(
        d / "q.usda",
        store,
        pts,
        faces,
        st,
        eye=(0.7, 0.5, 2.2),
        target=(0, 0, 0),
        vfov_deg=35.0,
        lights=(("distant", (0.3, 0.2, 1.0), 2.0),),
    )
    return read_asset(asset), open_store(store)


def box_down(image: np.ndarray, s: int) -> np.ndarray:
    h, w, c = image.shape
    return image.reshape(h // s, s, w // s, s, c).mean(axis=(1, 3))


@pytest.mark.parametrize("samples", [4, 9])
def test_samples_are_the_box_filtered_render_at_higher_resolution(minified, samples):
    scene, store = minified
    s = int(np.sqrt(samples))
    image, stats = render_scene(scene, store, RenderParams(SIZE, SIZE, samples=samples))
    big, _ = render_scene(scene, store, RenderParams(SIZE * s, SIZE * s, samples=1))
    expect = box_down(big, s)
    assert stats["samples"] == samples
    # equal but for the sub-pixel snapping of the vertices (1/256 of a pixel at each
    # size: a shift of 1/500 pixel moves the minified texture by ~0.01 texel)
    assert np.abs(image - expect).max() < 0.01
    # silhouettes are anti-aliased: partial coverage in alpha, none with one sample
    alpha = image[..., 3]
    assert np.any((alpha > 0) & (alpha < 1))
    one, _ = render_scene(scene, store, RenderParams(SIZE, SIZE, samples=1))
    assert set(np.unique(one[..., 3])) == {0.0, 1.0}
    assert np.abs(one - expect).max() > 0.05  # the centre samples alone are far off


def test_more_samples_approach_the_filtered_reference(minified):
    scene, store = minified
    ref = box_down(render_scene(scene, store, RenderParams(SIZE * 8, SIZE * 8, samples=1))[0], 8)
    errors = []
    for samples in (1, 4, 16):
        image, _ = render_scene(scene, store, RenderParams(SIZE, SIZE, samples=samples))
        errors.append(np.sqrt(np.mean((image - ref)[..., :3] ** 2)))
    assert errors[0] > errors[1] > errors[2], errors


def test_samples_must_be_a_square():
    with pytest.raises(ParameterError, match="square"):
        RenderParams(8, 8, samples=3)
    assert RenderParams(8, 8).samples == 4


def test_batches_of_a_frame_read_each_condition_once_and_match_one_batch(minified, monkeypatch):
    import importlib

    from hdt_pipeline.lookup import shading

    render_module = importlib.import_module("hdt_pipeline.render.render")

    scene, store = minified
    params = RenderParams(SIZE, SIZE, samples=4, interp="cubic")
    whole, _ = render_scene(scene, store, params)  # one batch of 4 x 24^2 samples
    reads = []
    real = shading.read_conditions
    monkeypatch.setattr(
        shading, "read_conditions", lambda s, rows: reads.append(rows) or real(s, rows)
    )
    monkeypatch.setattr(render_module, "BATCH_SAMPLES", SIZE * SIZE)  # a quarter of the pixels
    batched, stats = render_scene(scene, store, params)
    pix = np.repeat(np.arange(SIZE * SIZE), 4)
    parts = render_module._pixel_batches(pix, SIZE * SIZE, 4)
    assert [p.stop - p.start for p in parts] == [SIZE * SIZE] * 4
    assert len(reads) > 1  # a later batch read the conditions the first did not need
    rows = np.concatenate(reads)
    assert rows.size == np.unique(rows).size == stats["conditions_read"]
    np.testing.assert_array_equal(batched, whole)
