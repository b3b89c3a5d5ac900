"""Export: a condition (captured or synthesized) out as a tagged image; round trips."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest
from test_ingest_support import CONDITIONS_DEG, bonn, random_images, write_capture

from hdt_pipeline import colour, colour_names, images
from hdt_pipeline.cli import main as cli
from hdt_pipeline.errors import InputError, ParameterError, StoreError
from hdt_pipeline.export import ExportParams, export, find_condition
from hdt_pipeline.ingest import IngestParams, ingest
from hdt_pipeline.store import open_store, read_conditions, write_group

LINEAR = colour_names.LINEAR_REC709
SRGB = colour_names.SRGB_REC709


@pytest.fixture
def acescg_store(tmp_path, rng):
    """A 5-condition ACEScg float16 store ingested from linear Rec.709 half EXRs."""
    src = write_capture(tmp_path / "cap", random_images(rng, 5))
    return open_store(ingest(src, tmp_path / "s.hdt")["store"])


def _tags(path) -> tuple[str, str]:
    inp = oiio.ImageInput.open(str(path))
    spec = inp.spec()
    inp.close()
    return spec.get_string_attribute("oiio:ColorSpace"), spec.get_string_attribute("colorInteropID")


def _assert_tagged(path, space: str) -> None:
    """The file's oiio:ColorSpace names ``space`` (or its interop ID) and any interop ID agrees;
    EXR and PNG must carry the interop ID."""
    cs, iid = _tags(path)
    assert colour.canonical_colorspace(cs) == space
    assert iid in ("", colour.interop_id(space))
    if path.suffix in (".exr", ".png"):
        assert iid == colour.interop_id(space) != ""


def test_linear_half_exr_round_trip_is_bit_exact(tmp_path, rng):
    px = random_images(rng, 5, hi=4.0)
    px[0][0, 0] = [65504.0, 1e-7, 0.0]  # float16 extremes: max and a subnormal
    src = write_capture(tmp_path / "cap", px)
    ingest(src, tmp_path / "s.hdt", IngestParams(working_space=LINEAR))
    for i in range(5):
        out = tmp_path / f"out{i}.exr"
        export(tmp_path / "s.hdt", ExportParams(i), out)
        original = images.read_image(src.parent / bonn(CONDITIONS_DEG[i], "exr"))
        back = images.read_image(out)
        assert images.read_info(out).dtype == "half"
        np.testing.assert_array_equal(back, original)
        _assert_tagged(out, LINEAR)


def _png_round_trip(tmp_path, rng, dtype):
    """16-bit sRGB PNGs -> ACEScg store -> 16-bit sRGB PNGs: (original, back) code values."""
    px = random_images(rng, 3)
    src = write_capture(tmp_path / "cap", px, colorspace=SRGB, ext="png", dtype="uint16")
    ingest(src, tmp_path / "s.hdt", IngestParams(dtype=dtype))
    pairs = []
    for i in range(3):
        out = tmp_path / f"out{i}.png"
        summary = export(tmp_path / "s.hdt", ExportParams(i), out)
        assert summary["colorspace"] == SRGB and summary["bit_depth"] == "uint16"
        _assert_tagged(out, SRGB)
        original = images.read_image(src.parent / bonn(CONDITIONS_DEG[i], "png"))
        pairs.append((original, images.read_image(out)))
    return [np.stack(p) for p in zip(*pairs, strict=True)]


def test_srgb_png_round_trip_within_quantisation(tmp_path, rng):
    """Through a float32 store: within one 16-bit code value."""
    original, back = _png_round_trip(tmp_path, rng, "float32")
    assert np.abs(np.round(back * 65535) - np.round(original * 65535)).max() <= 1


def test_srgb_png_round_trip_through_half_store(tmp_path, rng):
    """Through the default float16 store the ACEScg values carry 11 bits: in linear light
    each pixel comes back within 2^-10 of its largest component (two half roundings seen
    through the gamut matrices); dark saturated pixels can then move by a few hundred
    16-bit sRGB codes, so the bit-depth-exact round trip needs --dtype float32."""
    original, back = _png_round_trip(tmp_path, rng, "float16")
    lin_o = colour.convert(original, SRGB, LINEAR)
    lin_b = colour.convert(back, SRGB, LINEAR)
    err = np.abs(lin_b - lin_o).max(axis=-1)
    assert (err <= 2.0**-10 * lin_o.max(axis=-1) + 2.0 / 65535 / 12.92).all()


def test_default_spaces_and_tags_by_format(tmp_path, acescg_store):
    for name, space, depth in [
        ("a.exr", "ACEScg", "half"),
        ("a.hdr", LINEAR, "float"),
        ("a.png", SRGB, "uint16"),
        ("a.tif", SRGB, "uint16"),
        ("a.jpg", SRGB, "uint8"),
    ]:
        s = export(acescg_store.path, ExportParams(1), tmp_path / name)
        assert (s["colorspace"], s["bit_depth"]) == (space, depth), name
        assert images.read_info(tmp_path / name).dtype == depth
        _assert_tagged(tmp_path / name, space)


def test_exported_values_are_converted(tmp_path, acescg_store):
    out = tmp_path / "lin.exr"
    summary = export(
        acescg_store.path, ExportParams(2, colorspace="lin_rec709", bit_depth="float"), out
    )
    assert summary["colorspace"] == LINEAR
    want = colour.convert(read_conditions(acescg_store, 2), "ACEScg", LINEAR)
    np.testing.assert_array_equal(images.read_image(out), want)
    _assert_tagged(out, LINEAR)


def test_integer_output_clips_and_reports(tmp_path, rng):
    src = write_capture(tmp_path / "cap", random_images(rng, 2, hi=2.0))
    store = open_store(ingest(src, tmp_path / "s.hdt", IngestParams(working_space=LINEAR))["store"])
    out = tmp_path / "a.png"
    summary = export(store.path, ExportParams(1, colorspace=LINEAR, bit_depth="uint8"), out)
    texels = read_conditions(store, 1)
    assert summary["clipped_fraction"] == pytest.approx(float((texels > 1.0).mean()), abs=1e-6)
    assert 0.3 < summary["clipped_fraction"] < 0.7
    want = np.round(np.clip(texels, 0.0, 1.0) * 255)
    np.testing.assert_array_equal(np.round(images.read_image(out) * 255), want)


def test_condition_by_angles_exact_and_nearest(tmp_path, acescg_store):
    assert find_condition(acescg_store, (30.0, 60.0, 30.0, 240.0)) == 3
    assert find_condition(acescg_store, (30.0, 420.0, 30.0, -120.0)) == 3  # phi wraps
    assert find_condition(acescg_store, (0.0, 123.0, 30.0, 0.0)) == 1  # phi free at theta 0
    with pytest.raises(InputError) as exc:
        find_condition(acescg_store, (30.0, 60.0, 60.0, 290.0))
    assert exc.value.field == "condition"
    assert "nearest is 4 (30,60,60,300)" in exc.value.problem


def test_synthesis_tile_is_the_gathered_exemplar(tmp_path, acescg_store, rng):
    smap = np.stack([rng.integers(0, 12, (20, 30)), rng.integers(0, 16, (20, 30))], axis=-1).astype(
        np.int32
    )
    write_group(acescg_store.path, "synthesis/towel", {"source_map": smap}, {"method": "test"})
    out = tmp_path / "tile.exr"
    summary = export(acescg_store.path, ExportParams(3, synthesis="towel"), out)
    assert summary["shape"] == [20, 30, 3] and summary["synthesis"] == "towel"
    exemplar = read_conditions(acescg_store, 3)
    np.testing.assert_array_equal(images.read_image(out), exemplar[smap[..., 0], smap[..., 1]])


def test_cli_export(tmp_path, acescg_store, capsys):
    out = tmp_path / "c.exr"
    code = cli.main(
        ["export", str(acescg_store.path), "--condition", "0,0,30,120", "--out", str(out)]
    )
    assert code == 0
    assert "condition: 2" in capsys.readouterr().out
    np.testing.assert_array_equal(images.read_image(out), read_conditions(acescg_store, 2))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--condition", "9", "--out", "x.exr"], "error: --condition: index 9 out of range [0, 5)"),
        (
            ["--condition", "a,b", "--out", "x.exr"],
            "error: --condition: expected 4 comma-separated",
        ),
        (
            ["--condition", "0,0,30,121", "--out", "x.exr"],
            "error: --condition: no condition at 0,0,30,121 deg",
        ),
        (["--condition", "0", "--out", "x.bmp"], "unsupported image format"),
        (
            ["--condition", "0", "--out", "x.jpg", "--bit-depth", "half"],
            "x.jpg: bit_depth: .jpg cannot hold half pixels",
        ),
        (["--condition", "0", "--out", "x.exr", "--bit-depth", "int8"], "error: --bit-depth:"),
        (["--condition", "0", "--out", "x.exr", "--colorspace", "ACEScgg"], "unknown colour space"),
        (
            ["--condition", "0", "--out", "x.png", "--colorspace", "ACEScg"],
            "x.png: colorspace: PNG files cannot declare 'ACEScg' (it reads back as "
            "'lin_rec709_scene')",
        ),
        (
            ["--condition", "0", "--out", "x.tif", "--colorspace", "ACEScg"],
            "TIF files cannot declare 'ACEScg' (it reads back as untagged)",
        ),
        (["--condition", "0", "--out", "x.jpg", "--colorspace", "ACEScg"], "JPG files cannot"),
        (["--condition", "0", "--out", "x.hdr", "--colorspace", "ACEScg"], "HDR files cannot"),
        (["--condition", "0", "--out", "x.exr", "--synthesis", "nope"], "no 'synthesis/nope'"),
    ],
)
def test_cli_export_errors(tmp_path, acescg_store, capsys, args, message):
    args = [a if a != "x.exr" and not a.startswith("x.") else str(tmp_path / a) for a in args]
    assert cli.main(["export", str(acescg_store.path), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.glob("*x.*"))  # no image, no hidden temporary


def test_export_from_missing_store(tmp_path):
    with pytest.raises(StoreError):
        export(tmp_path / "none.hdt", ExportParams(0), tmp_path / "a.exr")
    with pytest.raises(ParameterError):
        ExportParams(0, bit_depth="uint32")
