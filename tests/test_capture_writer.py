"""``capture()``: image files, the manifest, atomicity, and the CLI around it."""

from __future__ import annotations

import json

import numpy as np
import OpenImageIO as oiio
import pytest

from hdt_pipeline import colour, colour_names, images
from hdt_pipeline.capture import (
    MANIFEST,
    CaptureParams,
    capture,
    condition_filename,
    render_conditions,
)
from hdt_pipeline.capture import writer as writer_mod
from hdt_pipeline.cli.main import main
from hdt_pipeline.errors import InputError, ParameterError
from hdt_pipeline.grids import GRID_NAMES, grid
from hdt_pipeline.schemas import schema_findings


def _siblings(path):
    return sorted(p.name for p in path.parent.iterdir() if p.name != path.name)


def test_exr_capture_files_manifest_and_oracle(tmp_path):
    out = tmp_path / "towel"
    s = capture(CaptureParams("towel", "coarse-light", 24, seed=2), out)
    g = grid("coarse-light")
    assert s["conditions"] == g.n == 19
    files = sorted(p.name for p in out.iterdir())
    assert len(files) == g.n + 1 and MANIFEST in files
    doc = json.loads((out / MANIFEST).read_text())
    assert schema_findings(doc, "capture") == []
    assert doc["colorspace"] == colour_names.LINEAR_REC709
    assert doc["generator"]["seed"] == 2 and doc["generator"]["params"]["loops"] == 16
    assert "cos(theta_light)" in doc["generator"]["radiance"]
    assert [e["file"] for e in doc["images"]] == [
        condition_filename(e["theta_view"], e["phi_view"], e["theta_light"], e["phi_light"], "exr")
        for e in doc["images"]
    ]
    cond = np.radians(
        [
            [e[k] for k in ("theta_view", "phi_view", "theta_light", "phi_light")]
            for e in doc["images"]
        ]
    )
    np.testing.assert_allclose(cond, g.conditions, atol=1e-7)
    oracle = render_conditions("towel", g.conditions, 24, seed=2)
    for k in (0, 7, 18):
        path = out / doc["images"][k]["file"]
        info = images.read_info(path)
        assert info.dtype == "half"
        # uncompressed: the cheapest to write and to ingest (writer.EXR_METADATA)
        assert oiio.ImageInput.open(str(path)).spec().get_string_attribute("compression") == "none"
        assert colour.canonical_colorspace(info.colorspace) == colour_names.LINEAR_REC709
        want = oracle[k].astype(np.float16).astype(np.float32)
        np.testing.assert_array_equal(images.read_image(path), want)
    assert _siblings(out) == []  # no temporary left beside it


def test_png_capture_is_srgb_encoded_16_bit(tmp_path):
    out = tmp_path / "weave"
    capture(CaptureParams("weave", "coarse-light", 16, format="png"), out)
    doc = json.loads((out / MANIFEST).read_text())
    assert doc["colorspace"] == colour_names.SRGB_REC709
    entry = doc["images"][5]
    assert entry["file"].endswith(".png")
    info = images.read_info(out / entry["file"])
    assert info.dtype == "uint16"
    assert colour.canonical_colorspace(info.colorspace) == colour_names.SRGB_REC709
    c = np.radians([[entry[k] for k in ("theta_view", "phi_view", "theta_light", "phi_light")]])
    want = colour.convert(
        render_conditions("weave", c, 16)[0], colour_names.LINEAR_REC709, colour_names.SRGB_REC709
    )
    np.testing.assert_allclose(
        images.read_image(out / entry["file"]), np.clip(want, 0, 1), atol=1.0 / 65535
    )


def test_worker_processes_write_the_same_files(tmp_path):
    """Same bytes whatever the number of processes (and the time of day)."""
    one = capture(CaptureParams("leather", "coarse-light", 16, workers=1), tmp_path / "one")
    two = capture(CaptureParams("leather", "coarse-light", 16, workers=2), tmp_path / "two")
    assert (one["workers"], two["workers"]) == (1, 2)
    names = sorted(p.name for p in (tmp_path / "one").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "two").iterdir())
    for name in names:
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()


def test_a_failed_run_leaves_nothing_and_keeps_the_old_capture(tmp_path, monkeypatch):
    out = tmp_path / "cap"
    capture(CaptureParams("towel", "coarse-light", 16), out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    calls = {"n": 0}
    real = writer_mod.write_image

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 5:
            raise OSError("disk full")
        return real(*args, **kwargs)

    monkeypatch.setattr(writer_mod, "write_image", flaky)
    with pytest.raises(OSError, match="disk full"):
        capture(CaptureParams("towel", "coarse-light", 16, seed=9), out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert _siblings(out) == []
    with pytest.raises(OSError):
        capture(CaptureParams("towel", "coarse-light", 16), tmp_path / "new")
    assert not (tmp_path / "new").exists() and _siblings(out) == []


def test_refuses_to_replace_a_directory_that_is_not_a_capture(tmp_path):
    keep = tmp_path / "notes"
    keep.mkdir()
    (keep / "thesis.txt").write_text("precious")
    with pytest.raises(InputError, match="refusing"):
        capture(CaptureParams("towel", "coarse-light", 16), keep)
    assert (keep / "thesis.txt").read_text() == "precious"


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"material": "velvet"}, "material"),
        ({"grid": "nope"}, "grid"),
        ({"size": 3}, "size"),
        ({"format": "jpg"}, "format"),
        ({"seed": -1}, "seed"),
        ({"workers": 0}, "workers"),
    ],
)
def test_bad_parameters_write_nothing(tmp_path, kwargs, field):
    args = {"material": "towel", "grid": "coarse-light", "size": 16, "format": "exr", "seed": 0}
    args.update(kwargs)
    with pytest.raises(ParameterError) as err:
        capture(CaptureParams(**args), tmp_path / "x")
    assert err.value.field == field and err.value.file is None
    assert list(tmp_path.iterdir()) == []


def test_file_names():
    assert condition_filename(0, 0, 45, 90, "exr") == "tl45_pl90_tv0_pv0.exr"
    assert condition_filename(15.0000001, 337.5, 22.5, 0, "png") == "tl22.5_pl0_tv15_pv337.5.png"
    for name in GRID_NAMES:  # every named grid gives distinct names
        entries = writer_mod.manifest_entries(grid(name), "exr")
        assert len({e["file"] for e in entries}) == grid(name).n


def test_cli_capture(tmp_path, hdt):
    out = tmp_path / "cli"
    r = hdt(
        "capture", "--material", "weave", "--grid", "coarse-light", "--size", "16",
        "--out", out, "--json",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["conditions"] == 19 and summary["conditions_per_second"] > 0
    assert summary["out"] == str(out)
    assert len(list(out.glob("*.exr"))) == 19 and (out / MANIFEST).is_file()


@pytest.mark.parametrize(
    "bad",
    [
        ["--grid", "paper999"],
        ["--material", "silk"],
        ["--size", "0"],
        ["--size", "big"],
        ["--format", "tiff"],
        ["--seed", "-3"],
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, bad):
    args = {"--material": "towel", "--grid": "coarse", "--size": "16", **dict([bad])}
    argv = ["capture", *[x for kv in args.items() for x in kv], "--out", str(tmp_path / "bad")]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse rejects what is not even a number
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "Traceback" not in err
    assert bad[0] in lines[0]
    assert not (tmp_path / "bad").exists()
