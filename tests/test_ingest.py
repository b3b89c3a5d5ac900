"""Ingest: manifests and Bonn-named folders into a store; colour, exposure, resampling."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from test_ingest_support import (
    CONDITIONS_DEG,
    bonn,
    nothing_written,
    random_images,
    write_capture,
)

from hdt_pipeline import colour, colour_names, images
from hdt_pipeline.cli import main as cli
from hdt_pipeline.errors import ParameterError
from hdt_pipeline.ingest import IngestParams, ingest, input_digests
from hdt_pipeline.ingest.resample import target_shape
from hdt_pipeline.ingest.stream import ordered_map
from hdt_pipeline.store import check_store, open_store, read_conditions

LINEAR = colour_names.LINEAR_REC709
SRGB = colour_names.SRGB_REC709


def _same_space(**kw) -> IngestParams:
    return IngestParams(working_space=LINEAR, **kw)


def test_manifest_ingest_converts_to_acescg_and_records_attrs(tmp_path, rng):
    px = random_images(rng, 5)
    src = write_capture(tmp_path / "cap", px, material="noise", grid="tiny")
    out = tmp_path / "s.hdt"
    summary = ingest(src, out)
    store = open_store(out)
    assert summary["conditions"] == store.n == 5
    assert store.shape == (12, 16, 3) and store.dtype == "float16"
    np.testing.assert_allclose(np.degrees(store.conditions), CONDITIONS_DEG, atol=1e-9)
    halves = [p.astype(np.float16).astype(np.float32) for p in px]  # the files are half
    want = np.stack([colour.convert(h, LINEAR, "ACEScg") for h in halves])
    np.testing.assert_array_equal(read_conditions(store, range(5)), want.astype(np.float16))
    a = store.attrs
    assert a["grid"] == "tiny"
    assert a["colorspace"] == {
        "config": colour_names.DEFAULT_CONFIG,
        "input": [LINEAR],
        "working": "ACEScg",
    }
    assert a["source"]["material"] == "noise" and a["source"]["images"] == 5
    assert a["provenance"]["stage"] == "ingest"
    assert a["provenance"]["params"]["working_space"] == "ACEScg"
    assert a["provenance"]["inputs"] == input_digests(src)
    assert check_store(out) == []


def test_folder_of_bonn_names(tmp_path, rng):
    px = random_images(rng, 4)
    order = [3, 0, 2, 1]  # written in a shuffled order: the store sorts by angles
    folder = write_capture(
        tmp_path / "bonn",
        [px[i] for i in order],
        [CONDITIONS_DEG[i] for i in order],
        ext="png",
        colorspace=SRGB,
        dtype="uint16",
        manifest=False,
    )
    (folder / "notes.txt").write_text("not an image")
    out = tmp_path / "s.hdt"
    summary = ingest(folder, out, _same_space(colorspace=SRGB))
    store = open_store(out)
    np.testing.assert_allclose(np.degrees(store.conditions), CONDITIONS_DEG[:4], atol=1e-9)
    assert summary["source"]["kind"] == "folder" and summary["source"]["ignored_files"] == 1
    assert store.attrs["grid"] == "manifest"
    got = read_conditions(store, 1)
    want = colour.convert(np.round(px[1] * 65535) / 65535, SRGB, LINEAR)
    np.testing.assert_allclose(got, want, rtol=1e-3, atol=1e-6)  # float16 store


def test_folder_needs_colorspace(tmp_path, rng, capsys):
    folder = write_capture(tmp_path / "bonn", random_images(rng, 2), manifest=False)
    out = tmp_path / "s.hdt"
    assert cli.main(["ingest", str(folder), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"error: {folder}: colorspace: a folder of images needs --colorspace NAME"
        " (the OCIO colour space of its files)\n"
    )
    assert nothing_written(out)


def test_bonn_names_with_decimals_and_signs(tmp_path, rng):
    folder = tmp_path / "bonn"
    folder.mkdir()
    images.write_image(folder / "tl015.5_pl-020_tv000_pv000.exr", rng.random((4, 4, 3)), LINEAR)
    store = open_store(ingest(folder, tmp_path / "s.hdt", IngestParams(colorspace=LINEAR))["store"])
    np.testing.assert_allclose(np.degrees(store.conditions), [[0, 0, 15.5, 340]], atol=1e-9)


def test_per_image_colorspace_and_exposure(tmp_path, rng):
    px = random_images(rng, 3)
    cap = tmp_path / "cap"
    src = write_capture(cap, px, extra=[{}, {"exposure": 2.5}, {}])
    # replace image 2 by a 16-bit sRGB PNG declared per image
    doc = json.loads(src.read_text())
    images.write_image(cap / "img2.png", px[2], SRGB, "uint16")
    doc["images"][2].update(file="img2.png", colorspace=SRGB, exposure=0.5)
    src.write_text(json.dumps(doc))
    store = open_store(ingest(src, tmp_path / "s.hdt", IngestParams(dtype="float32"))["store"])
    assert store.attrs["colorspace"]["input"] == sorted([LINEAR, SRGB])
    assert store.attrs["source"]["exposures"] == [0.5, 1.0, 2.5]
    got = read_conditions(store, [0, 1, 2])
    half = [p.astype(np.float16).astype(np.float32) for p in px]
    np.testing.assert_allclose(got[0], colour.convert(half[0], LINEAR, "ACEScg"), rtol=1e-6)
    np.testing.assert_allclose(
        got[1], 2.5 * colour.convert(half[1], LINEAR, "ACEScg"), rtol=1e-6, atol=1e-7
    )
    png = np.round(px[2] * 65535) / 65535
    np.testing.assert_allclose(
        got[2], 0.5 * colour.convert(png, SRGB, "ACEScg"), rtol=1e-5, atol=1e-7
    )


def test_colorspace_option_overrides_manifest_but_not_per_image(tmp_path, rng):
    px = random_images(rng, 2)
    src = write_capture(
        tmp_path / "cap", px, colorspace="ACEScg", extra=[{}, {"colorspace": LINEAR}]
    )
    store = open_store(ingest(src, tmp_path / "s.hdt", _same_space(colorspace=SRGB))["store"])
    assert store.attrs["colorspace"]["input"] == sorted([SRGB, LINEAR])
    half = px[0].astype(np.float16).astype(np.float32)
    np.testing.assert_allclose(
        read_conditions(store, 0), colour.convert(half, SRGB, LINEAR), rtol=1e-3, atol=1e-6
    )
    np.testing.assert_array_equal(read_conditions(store, 1), px[1].astype(np.float16))


def _box_halve(px: np.ndarray) -> np.ndarray:
    """Reference 2x2 box downsampling by plain loops."""
    h, w, c = px.shape
    out = np.zeros((h // 2, w // 2, c), np.float64)
    for y in range(h // 2):
        for x in range(w // 2):
            out[y, x] = px[2 * y : 2 * y + 2, 2 * x : 2 * x + 2].mean(axis=(0, 1))
    return out


def test_size_resamples_the_longer_side(tmp_path, rng):
    px = random_images(rng, 2, shape=(16, 32, 3))
    src = write_capture(tmp_path / "cap", px, dtype="float")
    box = ingest(src, tmp_path / "box.hdt", _same_space(size=16, filter="box", dtype="float32"))
    assert box["shape"] == [8, 16, 3]
    got = read_conditions(open_store(tmp_path / "box.hdt"), 0)
    np.testing.assert_allclose(got, _box_halve(px[0]), rtol=1e-5, atol=1e-6)
    # the default filter keeps a constant image constant and a smooth ramp close to the box
    ramp = np.broadcast_to(np.linspace(0.1, 0.9, 32, dtype=np.float32)[None, :, None], (16, 32, 3))
    src2 = write_capture(tmp_path / "ramp", [np.full((16, 32, 3), 0.25), ramp], dtype="float")
    ingest(src2, tmp_path / "bh.hdt", _same_space(size=16, dtype="float32"))
    const, smooth = read_conditions(open_store(tmp_path / "bh.hdt"), [0, 1])
    np.testing.assert_allclose(const, 0.25, rtol=1e-6)
    inner = (slice(None), slice(2, -2))  # away from the clamped edges
    np.testing.assert_allclose(smooth[inner], _box_halve(ramp)[inner], atol=2e-3)


def test_target_shape():
    assert target_shape(64, 64, 0) == (64, 64)
    assert target_shape(64, 64, 32) == (32, 32)
    assert target_shape(48, 64, 32) == (24, 32)
    assert target_shape(3, 300, 10) == (1, 10)


@pytest.mark.parametrize(
    ("ext", "dtype", "space"),
    [
        ("tif", "uint8", SRGB),
        ("tif", "uint16", SRGB),
        ("tif", "float", LINEAR),
        ("png", "uint8", SRGB),
        ("jpg", "uint8", SRGB),
        ("hdr", "float", LINEAR),
    ],
)
def test_other_formats_in(tmp_path, rng, ext, dtype, space):
    px = random_images(rng, 2, shape=(8, 8, 3))
    src = write_capture(tmp_path / "cap", px, colorspace=space, ext=ext, dtype=dtype)
    store = open_store(ingest(src, tmp_path / "s.hdt", _same_space(dtype="float32"))["store"])
    for i in range(2):
        decoded = images.read_image(src.parent / bonn(CONDITIONS_DEG[i], ext))
        want = colour.convert(decoded, space, LINEAR)
        np.testing.assert_allclose(read_conditions(store, i), want, rtol=1e-6, atol=1e-7)


def test_grey_and_rgba_inputs(tmp_path, rng):
    grey = random_images(rng, 2, shape=(8, 8, 1))
    src = write_capture(tmp_path / "g", grey, dtype="float")
    store = open_store(ingest(src, tmp_path / "g.hdt", _same_space(dtype="float32"))["store"])
    assert store.shape == (8, 8, 1)
    np.testing.assert_allclose(read_conditions(store, 1), grey[1], rtol=1e-6)
    # alpha is coverage, not colour: the store keeps R, G, B and says alpha was dropped
    rgba = random_images(rng, 2, shape=(8, 8, 4))
    src = write_capture(tmp_path / "a", rgba, dtype="float")
    summary = ingest(src, tmp_path / "a.hdt", _same_space(dtype="float32"))
    store = open_store(summary["store"])
    assert store.shape == (8, 8, 3)
    np.testing.assert_array_equal(read_conditions(store, 0), rgba[0][..., :3])
    assert "'A' dropped" in store.attrs["source"]["alpha"]
    assert store.attrs["source"]["file_channels"] == 4


def test_same_bytes_at_any_thread_count(tmp_path, rng):
    src = write_capture(tmp_path / "cap", random_images(rng, 5))
    a = ingest(src, tmp_path / "a.hdt", IngestParams(threads=1, size=8))
    b = ingest(src, tmp_path / "b.hdt", IngestParams(threads=2, size=8))
    sa, sb = open_store(a["store"]), open_store(b["store"])
    assert sa.attrs["checksums"] == sb.attrs["checksums"]
    np.testing.assert_array_equal(read_conditions(sa, range(5)), read_conditions(sb, range(5)))


def test_input_digests_follow_the_images(tmp_path, rng):
    px = random_images(rng, 3)
    src = write_capture(tmp_path / "cap", px)
    before = input_digests(src)
    stat_before = input_digests(src, IngestParams(hash_images="stat"))
    assert stat_before["images"] != before["images"]
    images.write_image(src.parent / bonn(CONDITIONS_DEG[1], "exr"), px[1] + 1.0, LINEAR)
    after = input_digests(src)
    assert after["manifest"] == before["manifest"]
    assert after["images"] != before["images"]
    assert input_digests(src, IngestParams(hash_images="stat"))["images"] != stat_before["images"]


def test_explicit_ocio_config_file(tmp_path, rng):
    cfg = tmp_path / "my.ocio"
    colour.load_config().serialize(str(cfg))
    src = write_capture(tmp_path / "cap", random_images(rng, 2), ocio_config="../my.ocio")
    store = open_store(ingest(src, tmp_path / "s.hdt")["store"])
    assert store.attrs["colorspace"]["config"] == str(src.parent / "../my.ocio")


def test_ocio_environment_is_ignored(tmp_path, rng, hdt):
    src = write_capture(tmp_path / "cap", random_images(rng, 2))
    out = tmp_path / "s.hdt"
    r = hdt("ingest", src, "--out", out, "--json", env={"OCIO": str(tmp_path / "missing.ocio")})
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["colorspace"]["config"] == colour_names.DEFAULT_CONFIG


@pytest.mark.parametrize(
    ("field", "value"),
    [("size", -1), ("size", 1.5), ("filter", "nearest"), ("dtype", "float64"), ("threads", 99)],
)
def test_params_are_validated(field, value):
    with pytest.raises(ParameterError) as exc:
        IngestParams(**{field: value})
    assert exc.value.field == field and exc.value.file is None


def test_ordered_map_keeps_order_and_bounds_the_window():
    pulled, state = [], {"active": 0, "peak": 0}
    lock = threading.Lock()

    def items():
        for i in range(40):
            pulled.append(i)
            yield i

    def work(i):
        with lock:
            state["active"] += 1
            state["peak"] = max(state["peak"], state["active"])
        time.sleep(0.001 * (i % 3))
        with lock:
            state["active"] -= 1
        return i * i

    got = []
    for k, r in enumerate(ordered_map(work, items(), threads=2, window=4)):
        assert len(pulled) - k <= 4  # never more than the window ahead of the consumer
        got.append(r)
    assert got == [i * i for i in range(40)]
    assert state["peak"] <= 2


def test_ordered_map_reraises_and_stops():
    started = []

    def work(i):
        started.append(i)
        if i == 3:
            raise ValueError("bad item")
        return i

    with pytest.raises(ValueError, match="bad item"):
        list(ordered_map(work, range(1000), threads=2, window=4))
    assert len(started) < 20
