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


@pytest.mark.parametrize("rows", [1, 5])
def test_bands_of_rows_give_the_one_band_image_bit_for_bit(minified, monkeypatch, rows):
    """Bands of 1 row and of 5 (not dividing the 24 rows; the last band is short),
    at 1 thread, against one band at 2: the same bytes (a seam, a lost or doubled
    row or a band's coverage off would show), each condition read once."""
    import numba

    from hdt_pipeline.lookup import shading

    scene, store = minified
    params = RenderParams(SIZE, SIZE, samples=4, interp="cubic")
    whole, whole_stats = render_scene(scene, store, params, rows=SIZE)
    alpha = whole[..., 3]
    assert np.any((alpha > 0) & (alpha < 1)) and np.any(alpha == 0) and np.any(alpha == 1)
    reads = []
    real = shading.read_conditions
    monkeypatch.setattr(
        shading, "read_conditions", lambda s, r, *a: reads.append(r) or real(s, r, *a)
    )
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        banded, stats = render_scene(scene, store, params, rows=rows)
    finally:
        numba.set_num_threads(threads)
    assert len(reads) > 1  # a later band read the conditions the first did not need
    read = np.concatenate(reads)
    assert read.size == np.unique(read).size == stats["conditions_read"]
    assert banded.tobytes() == whole.tobytes()
    assert stats["pixels_covered"] == whole_stats["pixels_covered"] == np.count_nonzero(alpha)
    assert stats["conditions_read"] == whole_stats["conditions_read"]


def test_the_default_band_holds_whole_rows_of_at_most_band_samples():
    import importlib

    render_module = importlib.import_module("hdt_pipeline.render.render")
    band = render_module.band_rows
    assert band(1024, 4) == render_module.BAND_SAMPLES // 4096 == 256
    assert band(4096, 16) * 4096 * 16 <= render_module.BAND_SAMPLES
    assert band(16384, 64) == 1  # a row of the largest frame at the most samples
