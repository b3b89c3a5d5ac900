"""Integrity on read: a damaged file stops every stage before it computes, naming the file.

A store with an analysis, a synthesis and an asset over it is built once; each
test damages a copy (one flipped bit in one file) and runs a stage on it from
the command line: exit 2, one line ``error: <file>: checksum mismatch ...``,
and nothing written.
"""

from __future__ import annotations

import importlib
import shutil
from pathlib import Path

import numpy as np
import pytest
from test_render_support import analytic_btf, make_store, quad, write_asset

from hdt_pipeline.analysis import AnalysisParams, analyze
from hdt_pipeline.cli import main as cli
from hdt_pipeline.errors import StoreError
from hdt_pipeline.grids import grid
from hdt_pipeline.store import (
    check_store,
    groups,
    has_group,
    open_store,
    read_conditions,
    read_group,
)
from hdt_pipeline.synthesis import SynthesisParams, synthesize

GRID = "paper127-light"  # 127 conditions: one shard, which every read touches
SIZE = 16
SHARD = Path("texels", "c", "0", "0", "0", "0")
FEATURES = Path(groups.ANALYSIS, groups.FEATURES, "c", "0", "0", "0")

integrity = importlib.import_module("hdt_pipeline.store._integrity")


@pytest.fixture(scope="module")
def intact(tmp_path_factory) -> Path:
    """A folder with ``s.hdt`` (texels, analysis, synthesis ``tile``) and ``a.usda`` over it."""
    d = tmp_path_factory.mktemp("intact")
    store = make_store(d / "s.hdt", GRID, SIZE)
    analyze(store, AnalysisParams(keep=8, features=4, refine=0))
    synthesize(store, SynthesisParams(width=SIZE, height=SIZE, method="pixel"), "tile")
    pts, faces, st = quad()
    write_asset(
        d / "a.usda", store, pts, faces, st, eye=(0, 0, 3), target=(0, 0, 0), synthesis="tile"
    )
    return d


@pytest.fixture
def damaged(intact, tmp_path) -> Path:
    """A copy of the intact folder; :func:`flip` damages one of its files."""
    shutil.copytree(intact, tmp_path / "w")
    return tmp_path / "w"


def flip(path: Path, offset: int = 100) -> None:
    """Flip one bit of the file at ``offset`` (inside the data, not zarr's shard index)."""
    raw = bytearray(path.read_bytes())
    raw[offset] ^= 0x01
    path.write_bytes(bytes(raw))


def run_stage(capsys, *args) -> tuple[int, list[str]]:
    code = cli.main([str(a) for a in args])
    return code, [line for line in capsys.readouterr().err.splitlines() if line.startswith("error")]


def assert_refused(code: int, errors: list[str], damaged_file: Path) -> None:
    assert code == 2
    assert len(errors) == 1
    assert errors[0].startswith(f"error: {damaged_file}: checksum mismatch")


def test_intact_store_reads_the_same_values(intact):
    store = open_store(intact / "s.hdt")
    np.testing.assert_array_equal(
        read_conditions(store, range(store.n)), analytic_btf(grid(GRID).conditions, SIZE)
    )
    np.testing.assert_array_equal(store.conditions, grid(GRID).conditions)
    arrays, _ = read_group(store.path, groups.synthesis("tile"))
    assert arrays[groups.SOURCE_MAP].shape == (SIZE, SIZE, 2)
    assert check_store(store.path) == []


def test_analyze_stops_on_a_damaged_shard(damaged, capsys):
    store = damaged / "s.hdt"
    shutil.rmtree(store / groups.ANALYSIS)
    flip(store / SHARD)
    code, errors = run_stage(capsys, "analyze", store, "--keep", "8", "--features", "4")
    assert_refused(code, errors, store / SHARD)
    assert not has_group(store, groups.ANALYSIS)
    assert not [p for p in store.iterdir() if p.name.startswith(".")]


def test_synthesize_stops_on_a_damaged_shard(damaged, capsys):
    store = damaged / "s.hdt"
    flip(store / SHARD)
    code, errors = run_stage(
        capsys, "synthesize", store, "--size", SIZE, "--method", "pixel", "--name", "again"
    )
    assert_refused(code, errors, store / SHARD)
    assert not has_group(store, groups.synthesis("again"))


def test_synthesize_stops_on_a_damaged_analysis_array(damaged, capsys):
    store = damaged / "s.hdt"
    flip(store / FEATURES, offset=8)
    code, errors = run_stage(
        capsys, "synthesize", store, "--size", SIZE, "--method", "pixel", "--name", "again"
    )
    assert_refused(code, errors, store / FEATURES)
    assert not has_group(store, groups.synthesis("again"))


def test_export_stops_on_a_damaged_shard(damaged, capsys):
    store = damaged / "s.hdt"
    flip(store / SHARD)
    out = damaged / "c.exr"
    code, errors = run_stage(
        capsys, "export", store, "--condition", "0,0,30,0", "--synthesis", "tile", "--out", out
    )
    assert_refused(code, errors, store / SHARD)
    assert not out.exists()
    assert sorted(p.name for p in damaged.iterdir()) == ["a.usda", "s.hdt"]


def test_render_stops_on_a_damaged_shard(damaged, capsys):
    store = damaged / "s.hdt"
    flip(store / SHARD)
    out = damaged / "r.exr"
    code, errors = run_stage(
        capsys, "render", damaged / "a.usda", "--out", out, "--png", damaged / "r.png",
        "--width", "16", "--height", "16", "--interp", "nearest",
    )  # fmt: skip
    assert_refused(code, errors, store / SHARD)
    assert sorted(p.name for p in damaged.iterdir()) == ["a.usda", "s.hdt"]


def test_damaged_conditions_are_refused_on_open(damaged):
    store = damaged / "s.hdt"
    conditions = store / "conditions" / "c" / "0" / "0"
    flip(conditions, offset=8)
    with pytest.raises(StoreError, match="checksum mismatch") as info:
        open_store(store)
    assert info.value.file == str(conditions)


def test_a_missing_shard_is_refused_not_read_as_zeros(damaged):
    store = open_store(damaged / "s.hdt")
    (store.path / SHARD).unlink()
    with pytest.raises(StoreError, match="file missing") as info:
        read_conditions(store, 3)
    assert info.value.file == str(store.path / SHARD)


def test_a_shard_is_verified_once_per_opened_store(intact, monkeypatch):
    checked = []
    real = integrity.file_checksum

    def spy(path):
        checked.append(Path(path))
        return real(path)

    monkeypatch.setattr(integrity, "file_checksum", spy)
    store = open_store(intact / "s.hdt")
    for index in (3, [7, 90], 120):  # partial reads of the one shard
        read_conditions(store, index)
    assert checked == [intact / "s.hdt" / SHARD]
    read_conditions(open_store(intact / "s.hdt"), 3)  # a new Store verifies again
    assert checked == [intact / "s.hdt" / SHARD] * 2
