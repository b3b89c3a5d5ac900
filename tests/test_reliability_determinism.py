"""Determinism: the whole chain's outputs are byte-identical across runs and thread counts.

A small case goes through every stage's CLI (capture coarse 16 px -> ingest
-> analyze -> synthesize -> map a cushion -> render 48 px) twice, in fresh
folders, once with one numba and one BLAS thread (``NUMBA_NUM_THREADS=1``,
``OPENBLAS_NUM_THREADS=1``) and once with 2 of each; every file written
(capture images and manifest, store arrays and attributes, analysis, source
map, USD asset, baked texture, render EXR and PNG) must be the same bytes.
Identical results from two runs at different thread counts show both
properties at once (a run-to-run difference would show up as well).

The stages run one after the other in one subprocess per chain (through
``hdt_pipeline.cli.main.main``), so the thread count is fixed before numba
starts and the interpreter starts once per chain.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import thread_env

from hdt_pipeline.mapping.cushion import cushion_mesh, write_obj

SYNTHESIZE = ["--size", "24", "--patch", "8", "--overlap", "3", "--metric-conditions", "8"]
VIEW = ["--camera-pos", "0.5,0.45,0.9", "--light-dir=-0.4,1,0.8", "--bake-size", "16"]
CHAIN = [
    ["capture", "--material", "towel", "--grid", "coarse", "--size", "16", "--out", "capture"],
    ["ingest", "capture", "--out", "towel.hdt"],
    ["analyze", "towel.hdt"],
    ["synthesize", "towel.hdt", "--name", "tile", *SYNTHESIZE],
    ["map", "cushion.obj", "--store", "towel.hdt", "--synthesis", "tile", "--out", "a.usda", *VIEW],
    [
        "render",
        "a.usda",
        "--out",
        "render.exr",
        "--png",
        "render.png",
        "--width",
        "48",
        "--height",
        "48",
    ],
]
RUNNER = (
    "import json, sys\n"
    "from hdt_pipeline.cli.main import main\n"
    "for args in json.loads(sys.argv[1]):\n"
    "    code = main(args)\n"
    "    if code:\n"
    "        sys.exit(f'hdt {args[0]} exited {code}')\n"
)


def run_chain(folder: Path, threads: int) -> None:
    folder.mkdir()
    write_obj(folder / "cushion.obj", cushion_mesh(segments=8))
    env = {**os.environ, **thread_env(threads)}
    proc = subprocess.run(
        [sys.executable, "-c", RUNNER, json.dumps(CHAIN)],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr


def file_digests(folder: Path) -> dict[str, str]:
    """sha256 of every file under ``folder``, by relative path."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("determinism")
    for threads in (1, 2):
        run_chain(root / f"threads{threads}", threads)
    return root / "threads1", root / "threads2"


def test_every_stage_wrote_its_outputs(two_runs):
    files = set(file_digests(two_runs[0]))
    expected = {
        "capture/capture.json",
        "towel.hdt/zarr.json",
        "towel.hdt/texels/zarr.json",
        "towel.hdt/analysis/zarr.json",
        "towel.hdt/synthesis/tile/zarr.json",
        "a.usda",
        "render.exr",
        "render.png",
    }
    assert expected <= files
    assert any(f.startswith("towel.hdt/synthesis/tile/source_map/") for f in files)
    assert sum(f.startswith("capture/") and f.endswith(".exr") for f in files) == 361


def test_outputs_are_byte_identical_across_runs_and_thread_counts(two_runs):
    one, two = (file_digests(folder) for folder in two_runs)
    assert sorted(one) == sorted(two)
    differ = sorted(name for name in one if one[name] != two[name])
    assert differ == [], f"{len(differ)} file(s) differ between the runs: {differ[:10]}"


#: What the demo must reproduce byte for byte: the store's arrays, the source map,
#: the USD asset and the render (the report and the pictures hold timings or fonts).
DEMO_OUTPUTS = ("materials/towel/store.hdt/", "asset.usda", "render.exr")


@pytest.mark.slow
def test_demo_outputs_are_byte_identical_across_thread_counts(tmp_path):
    digests = []
    for threads in (1, 2):
        out = tmp_path / f"demo{threads}"
        proc = subprocess.run(
            [sys.executable, "-m", "hdt_pipeline.cli.main", "demo", "--out", str(out)],
            env={**os.environ, **thread_env(threads)},
            capture_output=True,
            text=True,
            check=False,
        )
        assert proc.returncode == 0, proc.stderr
        files = file_digests(out)
        digests.append({k: v for k, v in files.items() if k.startswith(DEMO_OUTPUTS)})
    one, two = digests
    assert any(k.startswith("materials/towel/store.hdt/synthesis/tile/source_map") for k in one)
    assert sorted(one) == sorted(two)
    assert [k for k in one if one[k] != two[k]] == []
