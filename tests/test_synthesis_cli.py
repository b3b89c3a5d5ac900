"""``hdt synthesize`` from the command line: success, contact sheet, bad input -> exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_synthesis import blob_texels, make_store

from hdt_pipeline.images import read_image
from hdt_pipeline.store import read_group


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return make_store(tmp_path_factory.mktemp("cli") / "blobs.hdt", blob_texels())


def test_synthesize_cli_writes_group_and_sheet(hdt, store, tmp_path):
    sheet = tmp_path / "sheet.png"
    proc = hdt(
        "synthesize",
        store,
        "--size",
        "50x34",
        "--method",
        "quilt",
        "--patch",
        "12",
        "--overlap",
        "4",
        "--seed",
        "3",
        "--tileable",
        "--name",
        "q",
        "--contact-sheet",
        sheet,
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["group"] == "synthesis/q" and summary["size"] == [50, 34]
    assert set(summary["metrics"]) >= {"patch_coherence", "seam_error", "structure"}
    arrays, attrs = read_group(store, "synthesis/q")
    assert arrays["source_map"].shape == (34, 50, 2)
    assert attrs["params"]["tileable"] is True
    img = read_image(sheet)
    assert img.shape[0] > 100 and img.shape[2] >= 3
    assert float(np.std(img)) > 0.01


def test_default_name_is_the_method(hdt, store):
    proc = hdt("synthesize", store, "--size", "20", "--method", "pixel")
    assert proc.returncode == 0, proc.stderr
    assert "synthesis/pixel" in proc.stdout
    assert read_group(store, "synthesis/pixel")[0]["source_map"].shape == (20, 20, 2)


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--size", "0x10"], "--size"),
        (["--size", "abc"], "--size"),
        (["--size", "32", "--patch", "8", "--overlap", "8"], "overlap"),
        (["--size", "32", "--method", "magic"], "method"),
        (["--size", "32", "--patch", "64"], "patch"),
        (["--size", "32", "--name", "../evil"], "name"),
        (["--size", "32", "--seed", "x"], "--seed"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(hdt, store, args, needle):
    proc = hdt("synthesize", store, *args)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0]
    assert "Traceback" not in proc.stderr


def test_missing_analysis_exits_2(hdt, tmp_path):
    bare = make_store(tmp_path / "bare.hdt", blob_texels(n=2), analysis=False)
    proc = hdt("synthesize", bare, "--size", "32")
    assert proc.returncode == 2
    assert "hdt analyze" in proc.stderr


def test_missing_store_exits_2(hdt, tmp_path):
    proc = hdt("synthesize", tmp_path / "nothing.hdt", "--size", "32")
    assert proc.returncode == 2
    assert "not an hdt store" in proc.stderr
