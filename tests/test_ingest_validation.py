"""Every bad input of ``hdt ingest``: exit 2, one line naming file and field, nothing on disk."""

from __future__ import annotations

import json

import numpy as np
import OpenImageIO as oiio
import pytest
from test_ingest_support import CONDITIONS_DEG, bonn, nothing_written, random_images, write_capture

from hdt_pipeline import colour_names, images
from hdt_pipeline.cli import main as cli
from hdt_pipeline.store import open_store, read_conditions

LINEAR = colour_names.LINEAR_REC709


def _capture(tmp_path, n=3, **kw):
    rng = np.random.default_rng(7)
    return write_capture(tmp_path / "cap", random_images(rng, n), **kw)


def _edit(manifest, fn):
    doc = json.loads(manifest.read_text())
    fn(doc)
    manifest.write_text(json.dumps(doc))


def _image(manifest, i):
    return manifest.parent / bonn(CONDITIONS_DEG[i], "exr")


# each case: mutate the capture in place; return (file, field, words the problem must hold)
def missing_file(m):
    _image(m, 1).unlink()
    return _image(m, 1), "file", "file not found (listed in capture.json as images[1])"


def unreadable_file(m):
    _image(m, 2).write_bytes(b"this is not an image")
    return _image(m, 2), "file", "cannot read image"


def truncated_file(m):
    data = _image(m, 2).read_bytes()
    _image(m, 2).write_bytes(data[: len(data) // 2])
    return _image(m, 2), "pixels", "cannot decode image (truncated or corrupt)"


def shifted_data_window(m):
    """An EXR whose data window lies inside a larger display window, shifted by (4, 2)."""
    h, w, c = images.read_image(_image(m, 2)).shape
    spec = oiio.ImageSpec(w - 4, h - 4, c, "half")
    spec.x, spec.y, spec.full_x, spec.full_y = 4, 2, 0, 0
    spec.full_width, spec.full_height = w, h
    out = oiio.ImageOutput.create(str(_image(m, 2)))
    assert out.open(str(_image(m, 2)), spec)
    assert out.write_image(np.ones((h - 4, w - 4, c), np.float32))
    out.close()
    return _image(m, 2), "dataWindow", f"data window {w - 4}x{h - 4} at (4, 2) is not the display"


def duplicate_condition(m):
    # image 1 again under the angles of image 0, phi given differently but the same direction
    def fn(doc):
        doc["images"][1].update(dict(zip(("theta_view", "phi_view"), (0.0, 360.0), strict=True)))
        doc["images"][1].update(theta_light=0.0, phi_light=45.0)

    _edit(m, fn)
    return m, "images[1].file", "duplicate condition (0, 360, 0, 45 deg) also given by images[0]"


def mismatched_size(m):
    images.write_image(_image(m, 2), np.zeros((12, 15, 3)), LINEAR)
    return _image(m, 2), "size", "size 15x12 differs from 16x12"


def mismatched_channels(m):
    images.write_image(_image(m, 1), np.zeros((12, 16, 4)), LINEAR)
    return _image(m, 1), "channels", "4 channels differ from 3"


def theta_out_of_range(m):
    _edit(m, lambda doc: doc["images"][2].update(theta_light=90.0))
    return m, "images[2].theta_light", "theta must be in [0, 90) degrees, got 90"


def negative_theta(m):
    _edit(m, lambda doc: doc["images"][0].update(theta_view=-5))
    return m, "images[0].theta_view", "theta must be in [0, 90) degrees, got -5"


def nan_pixels(m):
    px = np.full((12, 16, 3), 0.5, np.float32)
    px[3, 4, 1] = np.nan
    px[5, 5, 0] = np.inf
    images.write_image(_image(m, 1), px, LINEAR)
    return _image(m, 1), "pixels", "2 NaN/Inf value(s), first at row 3, column 4, channel 1"


def float16_overflow(m):
    images.write_image(_image(m, 2), np.full((12, 16, 3), 70000.0), LINEAR, "float")
    return _image(m, 2), "pixels", "exceeds the float16 store's range (max 65504)"


def overflow_by_exposure(m):
    _edit(m, lambda doc: doc["images"][0].update(exposure=1e6))
    return _image(m, 0), "pixels", "exposure 1e+06 exceeds the float16 store's range"


def empty_manifest(m):
    _edit(m, lambda doc: doc.update(images=[]))
    return m, "images", "the manifest lists no images"


def schema_missing_angle(m):
    _edit(m, lambda doc: doc["images"][1].pop("phi_light"))
    return m, "images/1", "does not match schema capture: 'phi_light' is a required property"


def schema_unknown_key(m):
    _edit(m, lambda doc: doc["images"][0].update(gain=2))
    return m, "images/0", "Additional properties are not allowed ('gain' was unexpected)"


def not_json(m):
    m.write_text('{"schema": "hdt.capture/1", ')
    return m, None, "not valid JSON"


def unknown_colorspace(m):
    _edit(m, lambda doc: doc.update(colorspace="Linear Rec709"))
    return (
        m,
        "colorspace",
        "unknown colour space 'Linear Rec709'; closest: 'Linear Rec.2020', 'Linear Rec.709 (sRGB)'",
    )


def unknown_colorspace_per_image(m):
    _edit(m, lambda doc: doc["images"][2].update(colorspace="ACEScgg"))
    return m, "images[2].colorspace", "unknown colour space 'ACEScgg'; closest: 'ACEScg'"


CASES = [
    missing_file,
    unreadable_file,
    truncated_file,
    shifted_data_window,
    duplicate_condition,
    mismatched_size,
    mismatched_channels,
    theta_out_of_range,
    negative_theta,
    nan_pixels,
    float16_overflow,
    overflow_by_exposure,
    empty_manifest,
    schema_missing_angle,
    schema_unknown_key,
    not_json,
    unknown_colorspace,
    unknown_colorspace_per_image,
]


@pytest.mark.parametrize("case", CASES, ids=[c.__name__ for c in CASES])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, case):
    manifest = _capture(tmp_path)
    file, field, words = case(manifest)
    out = tmp_path / "out" / "s.hdt"
    assert cli.main(["ingest", str(manifest), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    where = f"error: {file}: {field}: " if field else f"error: {file}: "
    assert lines[0].startswith(where), lines[0]
    assert words in lines[0]
    assert "Traceback" not in captured.err and captured.out == ""
    assert not out.parent.exists() or nothing_written(out)


def test_every_problem_is_counted(tmp_path, capsys):
    manifest = _capture(tmp_path)
    missing_file(manifest)
    theta_out_of_range(manifest)
    assert cli.main(["ingest", str(manifest), "--out", str(tmp_path / "s.hdt")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {manifest}: images[2].theta_light: theta must be in")
    assert err.rstrip().endswith("(and 1 more problem)")


def test_phi_is_wrapped_not_rejected(tmp_path):
    manifest = _capture(tmp_path, n=2)
    _edit(manifest, lambda doc: doc["images"][1].update(phi_light=-20.0, phi_view=380.0))
    _edit(manifest, lambda doc: doc["images"][1].update(theta_view=10.0))
    out = tmp_path / "s.hdt"
    assert cli.main(["ingest", str(manifest), "--out", str(out)]) == 0
    np.testing.assert_allclose(
        np.degrees(open_store(out).conditions[1]), [10.0, 20.0, 30.0, 340.0], atol=1e-9
    )


def test_failed_ingest_keeps_the_previous_store(tmp_path, capsys):
    manifest = _capture(tmp_path)
    out = tmp_path / "s.hdt"
    assert cli.main(["ingest", str(manifest), "--out", str(out)]) == 0
    before = read_conditions(open_store(out), 2)
    truncated_file(manifest)  # fails while streaming, after the temporary store exists
    assert cli.main(["ingest", str(manifest), "--out", str(out)]) == 2
    assert "truncated" in capsys.readouterr().err
    np.testing.assert_array_equal(read_conditions(open_store(out), 2), before)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cap", "s.hdt"]


def test_real_process_exit_code_and_message(tmp_path, hdt):
    manifest = _capture(tmp_path)
    nan_pixels(manifest)
    out = tmp_path / "s.hdt"
    r = hdt("ingest", manifest, "--out", out)
    assert r.returncode == 2
    assert r.stderr.startswith(f"error: {_image(manifest, 1)}: pixels: 2 NaN/Inf")
    assert nothing_written(out)


def test_missing_source_and_bad_options(tmp_path, capsys):
    out = str(tmp_path / "s.hdt")
    assert cli.main(["ingest", str(tmp_path / "nope.json"), "--out", out]) == 2
    assert "capture source not found" in capsys.readouterr().err
    manifest = _capture(tmp_path)
    assert (
        cli.main(["ingest", str(manifest), "--out", out, "--working-space", "sRGB - Texture"]) == 2
    )
    assert capsys.readouterr().err.startswith("error: --working-space: 'sRGB Encoded Rec.709")
    assert cli.main(["ingest", str(manifest), "--out", out, "--ocio-config", "x.ocio"]) == 2
    assert capsys.readouterr().err == "error: x.ocio: ocio_config: OCIO config file not found\n"
    assert cli.main(["ingest", str(manifest), "--out", out, "--size", "-3"]) == 2
    assert capsys.readouterr().err.startswith("error: --size: expected a value in [0, 16384]")
    assert nothing_written(tmp_path / "s.hdt")


@pytest.mark.parametrize(
    ("entry", "field", "words"),
    [
        ({"theta_view": True}, "images/1/theta_view", "True is not of type 'number'"),
        ({"phi_view": "20"}, "images/1/phi_view", "'20' is not of type 'number'"),
        ({"file": ""}, "images/1/file", "should be non-empty"),
        ({"exposure": 0}, "images/1/exposure", "less than or equal to the minimum of 0"),
        ({"colorspace": 3}, "images/1/colorspace", "3 is not of type 'string'"),
    ],
)
def test_schema_messages_for_entry_values(tmp_path, capsys, entry, field, words):
    """Long manifests take a fast path past jsonschema; a bad entry still gets its message."""
    manifest = _capture(tmp_path)
    _edit(manifest, lambda doc: doc["images"][1].update(entry))
    out = tmp_path / "s.hdt"
    assert cli.main(["ingest", str(manifest), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {manifest}: {field}: does not match schema capture: ")
    assert words in err
    assert nothing_written(out)


def test_nan_exposure_is_rejected(tmp_path, capsys):
    manifest = _capture(tmp_path)
    _edit(manifest, lambda doc: doc["images"][2].update(exposure=float("nan")))
    assert cli.main(["ingest", str(manifest), "--out", str(tmp_path / "s.hdt")]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {manifest}: images[2].exposure: expected a finite exposure, got nan\n"


@pytest.mark.parametrize("exposure", [1.0, 0.5])  # the direct OCIO-to-half path and the general one
def test_values_that_round_to_the_half_maximum_are_kept(tmp_path, exposure):
    manifest = _capture(tmp_path, n=1, extra=[{"exposure": exposure}])
    images.write_image(
        _image(manifest, 0), np.full((12, 16, 3), 65510.0 / exposure), LINEAR, "float"
    )
    out = tmp_path / "s.hdt"
    assert cli.main(["ingest", str(manifest), "--out", str(out), "--working-space", LINEAR]) == 0
    np.testing.assert_array_equal(read_conditions(open_store(out), 0), 65504.0)


def test_a_rotated_jpeg_is_refused_naming_its_orientation(tmp_path, capsys):
    """A camera JPEG stored rotated (EXIF orientation 6) is reported, never ingested sideways."""
    rng = np.random.default_rng(3)
    pixels = random_images(rng, 3)
    manifest = write_capture(
        tmp_path / "cap", pixels, colorspace=colour_names.SRGB_REC709, ext="jpg", dtype="uint8"
    )
    rotated = manifest.parent / bonn(CONDITIONS_DEG[1], "jpg")
    h, w, c = pixels[1].shape
    spec = oiio.ImageSpec(w, h, c, "uint8")
    spec.attribute("Orientation", 6)
    out = oiio.ImageOutput.create(str(rotated))
    assert out.open(str(rotated), spec)
    assert out.write_image((pixels[1] * 255).astype(np.uint8))
    out.close()
    store = tmp_path / "s.hdt"
    assert cli.main(["ingest", str(manifest), "--out", str(store)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {rotated}: Orientation: EXIF orientation 6"), err
    assert nothing_written(store)
