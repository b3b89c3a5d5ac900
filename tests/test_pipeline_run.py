"""``hdt run`` with the real stages on a tiny pipeline: caching and downstream reruns."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from conftest import REPO

TINY = """
schema = "hdt.pipeline/1"
workdir = "out"

[materials.towel.capture]
material = "towel"
grid = "coarse"
size = 24

[materials.towel.analyze]
keep = 96
features = 4

[materials.towel.synthesize]
name = "t"
size = [40, 40]
method = "quilt"
patch = 12
overlap = 4
seed = 1

[materials.weave.capture]
material = "weave"
grid = "coarse"
size = 24

[scene]
mesh = "cushion.obj"
material = "towel"
camera_pos = [0.0, 0.4, 0.8]
camera_target = [0.0, 0.0, 0.0]
bake_size = 32
lights = [{ dir = [0.3, 0.8, 0.5] }]

[render]
width = 40
height = 40
"""


def _run(hdt, pipeline: Path, *extra: str) -> dict:
    proc = hdt("run", pipeline, "--json", *extra)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_rerun_skips_and_a_synthesis_change_reruns_only_downstream(hdt, tmp_path):
    shutil.copyfile(REPO / "examples" / "meshes" / "cushion.obj", tmp_path / "cushion.obj")
    pipeline = tmp_path / "tiny.toml"
    pipeline.write_text(TINY)

    first = _run(hdt, pipeline)
    assert first["ran"] == [
        "towel/capture",
        "towel/ingest",
        "towel/analyze",
        "towel/synthesize",
        "map",
        "render",
    ]
    assert first["skipped_materials"] == ["weave"]
    assert not (tmp_path / "out" / "materials" / "weave").exists()
    out = tmp_path / "out"
    for name in ("asset.usda", "render.exr", "render.png"):
        assert (out / name).is_file()
    render = first["stages"]["render"]["summary"]
    assert 0 < render["conditions_read"] < render["conditions_total"] == 361

    second = _run(hdt, pipeline)
    assert second["ran"] == [] and len(second["cached"]) == 6

    pipeline.write_text(TINY.replace("seed = 1", "seed = 2"))
    third = _run(hdt, pipeline)
    assert third["ran"] == ["towel/synthesize", "map", "render"]
    assert third["cached"] == ["towel/capture", "towel/ingest", "towel/analyze"]

    fourth = _run(hdt, pipeline, "--force", "map")
    assert fourth["ran"] == ["map", "render"]


def test_bad_pipeline_file_is_one_line(hdt, tmp_path):
    shutil.copyfile(REPO / "examples" / "meshes" / "cushion.obj", tmp_path / "cushion.obj")
    pipeline = tmp_path / "bad.toml"
    pipeline.write_text(TINY.replace('method = "quilt"', 'method = "paint"'))
    proc = hdt("run", pipeline)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1
    assert proc.stderr.startswith(f"error: {pipeline}: materials.towel.synthesize.method:")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("patch = 12", "patch = 2", "materials.towel.synthesize.patch"),
        ("size = 24\n", "size = 2\n", "materials.towel.capture.size"),
        (
            "dir = [0.3, 0.8, 0.5] }",
            "dir = [0.3, 0.8, 0.5], intensity = -1.0 }",
            "scene.lights.0.intensity",
        ),
        ("camera_pos = [0.0, 0.4, 0.8]", "camera_pos = [0.0, 0.0, 0.0]", "scene.camera_target"),
    ],
)
def test_a_bad_value_is_reported_on_its_key_before_any_stage_runs(hdt, tmp_path, old, new, key):
    """Ranges and choices come from the stages' dataclasses, not from the pipeline schema."""
    assert old in TINY
    shutil.copyfile(REPO / "examples" / "meshes" / "cushion.obj", tmp_path / "cushion.obj")
    pipeline = tmp_path / "bad.toml"
    pipeline.write_text(TINY.replace(old, new, 1))
    proc = hdt("run", pipeline)
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"error: {pipeline}: {key}: "), proc.stderr
    assert not (tmp_path / "out").exists()
