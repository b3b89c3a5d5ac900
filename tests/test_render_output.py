"""Writing a rendered frame (``render/output.py``): the PNG's display transform in bands
and threads gives the bytes of one pass, and a call leaves both files or neither."""

from __future__ import annotations

import numpy as np
import pytest

from hdt_pipeline.colour import to_display
from hdt_pipeline.colour_names import DEFAULT_CONFIG, DEFAULT_DISPLAY, DEFAULT_VIEW, LINEAR_REC709
from hdt_pipeline.errors import ImageError, InputError
from hdt_pipeline.render import output


@pytest.fixture
def image(rng):
    img = rng.uniform(0.0, 2.0, (37, 29, 4)).astype(np.float32)
    img[..., 3] = rng.uniform(0.0, 1.0, (37, 29))
    return img


def write(image, tmp_path, png="o.png", display=DEFAULT_DISPLAY, view=DEFAULT_VIEW):
    return output.write_outputs(
        image,
        LINEAR_REC709,
        tmp_path / "o.exr",
        tmp_path / png,
        DEFAULT_CONFIG,
        display,
        view,
        workers=2,
    )


def test_display_bands_and_threads_give_the_one_pass_bytes(image, monkeypatch):
    whole = to_display(image[..., :3], LINEAR_REC709, DEFAULT_DISPLAY, DEFAULT_VIEW, DEFAULT_CONFIG)
    monkeypatch.setattr(output, "DISPLAY_CHUNK", 3 * 29)  # bands of 3 rows, the last of 1
    for workers in (1, 2):
        png = output.png_pixels(
            image, LINEAR_REC709, DEFAULT_DISPLAY, DEFAULT_VIEW, DEFAULT_CONFIG, workers
        )
        assert png[..., :3].tobytes() == whole.tobytes()
        assert png[..., 3].tobytes() == image[..., 3].tobytes()


def test_rows_converted_as_they_come_give_the_one_pass_bytes(image, monkeypatch):
    whole = to_display(image[..., :3], LINEAR_REC709, DEFAULT_DISPLAY, DEFAULT_VIEW, DEFAULT_CONFIG)
    monkeypatch.setattr(output, "DISPLAY_CHUNK", 4 * 29)
    args = (image.shape[:2], LINEAR_REC709, DEFAULT_DISPLAY, DEFAULT_VIEW, DEFAULT_CONFIG, 2)
    with output.DisplayRows(*args) as rows:
        for row0, row1 in ((30, 37), (0, 11), (11, 30)):  # any order, bands of any size
            rows.add(image, row0, row1)
        png = rows.result()
    assert png[..., :3].tobytes() == whole.tobytes()
    assert png[..., 3].tobytes() == image[..., 3].tobytes()
    with pytest.raises(InputError, match="no view"):  # before any row is converted
        output.DisplayRows(*args[:3], "no such view", *args[4:])


def test_a_call_leaves_both_files_or_neither(image, tmp_path, monkeypatch):
    written = write(image, tmp_path)
    assert (tmp_path / "o.exr").is_file() and (tmp_path / "o.png").is_file()
    assert written["png"] == str(tmp_path / "o.png")
    for p in tmp_path.iterdir():
        p.unlink()
    with pytest.raises(InputError, match="no view"):
        write(image, tmp_path, view="no such view")
    assert not any(tmp_path.iterdir())
    with pytest.raises(ImageError):  # a PNG name no writer takes: the EXR is removed
        write(image, tmp_path, png="o.nosuchformat")
    assert not any(tmp_path.iterdir())

    def broken(*args, **kwargs):
        raise RuntimeError("display transform failed")

    monkeypatch.setattr(output, "to_display", broken)  # fails while the EXR is written
    with pytest.raises(RuntimeError, match="display transform failed"):
        write(image, tmp_path)
    assert not any(tmp_path.iterdir())


def test_a_failed_exr_write_removes_the_png(image, tmp_path, monkeypatch):
    import threading

    real = output.write_image
    png_written = threading.Event()

    def exr_fails_after_the_png(path, *args, **kwargs):
        if str(path).endswith(".png"):
            out = real(path, *args, **kwargs)
            png_written.set()
            return out
        assert png_written.wait(30)  # the PNG is written meanwhile
        raise ImageError(str(path), "disk full")

    monkeypatch.setattr(output, "write_image", exr_fails_after_the_png)
    with pytest.raises(ImageError, match="disk full"):
        write(image, tmp_path)
    assert png_written.is_set() and not any(tmp_path.iterdir())
