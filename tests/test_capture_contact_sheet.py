"""Contact sheets (``hdt_pipeline.contact_sheet``) and the capture's preview sheet."""

from __future__ import annotations

import numpy as np
import pytest

from hdt_pipeline.capture import preview_sheet
from hdt_pipeline.contact_sheet import contact_sheet
from hdt_pipeline.errors import InputError
from hdt_pipeline.images import read_image


def test_sheet_is_a_png_grid_with_the_images(tmp_path):
    ramp = np.linspace(0.0, 1.0, 32, dtype=np.float32)
    imgs = [
        np.zeros((32, 32, 3), np.float32),
        np.ones((32, 32, 3), np.float32),
        np.broadcast_to(ramp[None, :, None], (32, 32, 3)),
        np.full((16, 48), 0.18, np.float32),  # grey, other shape
    ]
    path = contact_sheet(imgs, ["black", "white", "ramp", "grey"], tmp_path / "s.png", columns=2)
    px = read_image(path)
    assert px.shape[0] > 100 and px.shape[1] > 100
    assert px.min() < 0.05 and px.max() > 0.6  # black and white cells are both there
    assert [p.name for p in tmp_path.iterdir()] == ["s.png"]


def test_sheet_rejects_bad_input(tmp_path):
    with pytest.raises(InputError, match="label"):
        contact_sheet([np.zeros((4, 4, 3))], ["a", "b"], tmp_path / "s.png")
    with pytest.raises(InputError, match="image 0"):
        contact_sheet([np.zeros((4, 4, 2))], ["a"], tmp_path / "s.png")
    assert not (tmp_path / "s.png").exists()


def test_preview_sheet_of_two_materials(tmp_path):
    path = preview_sheet(["towel", "weave"], 24, tmp_path / "p.png")
    px = read_image(path)
    assert px.std() > 0.05


def test_synthesis_cells_show_as_if_each_image_were_transformed_whole():
    from hdt_pipeline.colour import to_display
    from hdt_pipeline.colour_names import DEFAULT_CONFIG, LINEAR_REC709
    from hdt_pipeline.synthesis.sheet import displayed_cells
    from hdt_pipeline.tiles import gather

    rng = np.random.default_rng(3)
    texels = rng.random((2, 6, 5, 3), dtype=np.float32) * 4.0
    smap = np.stack([rng.integers(0, 6, (9, 11)), rng.integers(0, 5, (9, 11))], -1)
    cells = displayed_cells(texels, smap.astype(np.int32), LINEAR_REC709, -1.0)
    gain = np.float32(0.5)
    for k, tex in enumerate(texels):
        canvas = np.full((9, 11, 3), 0.3 * float(tex.mean()), np.float32)
        canvas[1:7, 3:8] = tex
        tile = gather(tex, smap)
        for got, scene in ((cells[2 * k], canvas), (cells[2 * k + 1], tile)):
            want = to_display(scene * gain, LINEAR_REC709, config=DEFAULT_CONFIG)
            np.testing.assert_array_equal(got, want)
