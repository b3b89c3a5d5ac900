"""``hdt capture`` -> ``hdt ingest`` -> ``hdt export`` reproduces every captured image."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hdt_pipeline import colour_names, images
from hdt_pipeline.cli import main as cli

GRID = "coarse-light"  # 19 conditions


@pytest.fixture(scope="module")
def captures(tmp_path_factory):
    """EXR and PNG captures of the towel (16 px), written by ``hdt capture``."""
    base = tmp_path_factory.mktemp("captures")
    for fmt in ("exr", "png"):
        args = ["capture", "--material", "towel", "--grid", GRID, "--size", "16"]
        assert cli.main([*args, "--out", str(base / fmt), "--format", fmt]) == 0
    return base


def _round_trip(tmp_path, capsys, folder, ingest_args, ext):
    """Ingest ``folder`` with the CLI and export every condition: [(original, exported)]."""
    store = tmp_path / "s.hdt"
    assert cli.main(["ingest", str(folder), "--out", str(store), *ingest_args]) == 0
    capsys.readouterr()
    doc = json.loads((folder / "capture.json").read_text())
    pairs = []
    for i, entry in enumerate(doc["images"]):
        out = tmp_path / f"c{i}.{ext}"
        assert cli.main(["export", str(store), "--condition", str(i), "--out", str(out)]) == 0
        pairs.append((images.read_image(folder / entry["file"]), images.read_image(out)))
    return pairs


def test_exr_capture_round_trip_is_bit_exact(tmp_path, capsys, captures):
    pairs = _round_trip(
        tmp_path, capsys, captures / "exr", ["--working-space", colour_names.LINEAR_REC709], "exr"
    )
    assert len(pairs) == 19
    assert any(o.max() > 0.1 for o, _ in pairs)  # not a black capture
    for original, back in pairs:
        np.testing.assert_array_equal(back, original)


def test_png_capture_round_trip_within_one_code(tmp_path, capsys, captures):
    pairs = _round_trip(tmp_path, capsys, captures / "png", ["--dtype", "float32"], "png")
    for original, back in pairs:
        assert np.abs(np.round(back * 65535) - np.round(original * 65535)).max() <= 1


def test_exported_angles_address_the_same_image(tmp_path, capsys, captures):
    store = tmp_path / "s.hdt"
    folder = captures / "exr"
    assert cli.main(["ingest", str(folder), "--out", str(store), "--json"]) == 0
    capsys.readouterr()
    entry = json.loads((folder / "capture.json").read_text())["images"][7]
    spec = ",".join(str(entry[k]) for k in ("theta_view", "phi_view", "theta_light", "phi_light"))
    assert (
        cli.main(["export", str(store), "--condition", spec, "--out", str(tmp_path / "a.exr")]) == 0
    )
    assert (
        cli.main(["export", str(store), "--condition", "7", "--out", str(tmp_path / "b.exr")]) == 0
    )
    np.testing.assert_array_equal(
        images.read_image(tmp_path / "a.exr"), images.read_image(tmp_path / "b.exr")
    )
