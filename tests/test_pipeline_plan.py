"""Pipeline files and stage caching, with stand-in stage runners (no real stage work)."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

from hdt_pipeline.errors import InputError, ParameterError, SchemaError
from hdt_pipeline.pipeline import config
from hdt_pipeline.pipeline.config import STAGE_KINDS, VALIDATED_KEY, load_pipeline
from hdt_pipeline.pipeline.runner import run_plan
from hdt_pipeline.pipeline.stages import STAGE_ADAPTERS, StageAdapter

PIPELINE = """
schema = "hdt.pipeline/1"
workdir = "out"

[materials.towel.capture]
material = "towel"
grid = "coarse"
size = 16

[materials.towel.synthesize]
size = [32, 32]
method = "quilt"

[materials.weave.capture]
material = "weave"
grid = "coarse"
size = 16

[scene]
mesh = "mesh.obj"
material = "towel"
"""


def write_pipeline(tmp_path: Path, text: str = PIPELINE) -> Path:
    (tmp_path / "mesh.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    p = tmp_path / "pipe.toml"
    p.write_text(textwrap.dedent(text))
    return p


def fake_runners(calls: list[str]):
    """Stand-in adapters: no validation; running writes the stage's outputs."""

    def make(kind):
        def run(stage, plan, params, progress):
            calls.append(stage.key)
            for out in stage.outputs:
                out.parent.mkdir(parents=True, exist_ok=True)
                if out.suffix in (".hdt", "") or kind in ("capture", "analyze", "synthesize"):
                    out.mkdir(parents=True, exist_ok=True)
                else:
                    out.write_text(kind)
            return {"kind": kind}

        return StageAdapter(build=lambda stage, plan: None, run=run)

    return {k: make(k) for k in STAGE_KINDS}


def test_unbound_material_is_skipped(tmp_path):
    plan = load_pipeline(write_pipeline(tmp_path))
    assert plan.skipped_materials == ("weave",)
    assert [s.key for s in plan.stages] == [
        "towel/capture",
        "towel/ingest",
        "towel/analyze",
        "towel/synthesize",
        "map",
        "render",
    ]


def test_second_run_skips_everything_and_a_param_change_reruns_downstream(tmp_path):
    path = write_pipeline(tmp_path)
    calls: list[str] = []
    first = run_plan(load_pipeline(path), fake_runners(calls))
    assert len(first["ran"]) == 6
    calls.clear()
    second = run_plan(load_pipeline(path), fake_runners(calls))
    assert calls == [] and len(second["cached"]) == 6
    for key, st in second["stages"].items():  # the seconds of the run that made each one
        assert st["seconds"] == 0.0 and st["seconds_when_ran"] == first["stages"][key]["seconds"]
    path.write_text(path.read_text().replace('method = "quilt"', 'method = "hybrid"'))
    third = run_plan(load_pipeline(path), fake_runners(calls))
    assert third["ran"] == ["towel/synthesize", "map", "render"]
    assert set(third["cached"]) == {"towel/capture", "towel/ingest", "towel/analyze"}


def test_force_reruns_from_a_stage(tmp_path):
    path = write_pipeline(tmp_path)
    run_plan(load_pipeline(path), fake_runners([]))
    calls: list[str] = []
    run_plan(load_pipeline(path), fake_runners(calls), force="analyze")
    assert calls == ["towel/analyze", "towel/synthesize", "map", "render"]
    with pytest.raises(InputError, match="--force"):
        run_plan(load_pipeline(path), fake_runners([]), force="paint")


def test_missing_output_reruns_that_stage_and_downstream(tmp_path):
    path = write_pipeline(tmp_path)
    run_plan(load_pipeline(path), fake_runners([]))
    (tmp_path / "out" / "asset.usda").unlink()
    calls: list[str] = []
    run_plan(load_pipeline(path), fake_runners(calls))
    assert calls == ["map", "render"]


def test_changed_mesh_reruns_map(tmp_path):
    path = write_pipeline(tmp_path)
    run_plan(load_pipeline(path), fake_runners([]))
    (tmp_path / "mesh.obj").write_text("v 0 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\n")
    calls: list[str] = []
    run_plan(load_pipeline(path), fake_runners(calls))
    assert calls == ["map", "render"]


def test_failed_stage_is_not_recorded(tmp_path):
    path = write_pipeline(tmp_path)
    runners = fake_runners([])

    def boom(stage, plan, params, progress):
        raise RuntimeError("synthesis crashed")

    runners["synthesize"] = StageAdapter(build=lambda stage, plan: None, run=boom)
    with pytest.raises(RuntimeError):
        run_plan(load_pipeline(path), runners)
    state = json.loads((tmp_path / "out" / ".hdt-run.json").read_text())
    assert set(state) - {VALIDATED_KEY} == {"towel/capture", "towel/ingest", "towel/analyze"}


def test_a_document_the_last_run_validated_is_not_checked_again(tmp_path, monkeypatch):
    path = write_pipeline(tmp_path)
    run_plan(load_pipeline(path), fake_runners([]))
    checked = []
    real = config.validate
    monkeypatch.setattr(config, "validate", lambda *a, **k: (checked.append(a[1]), real(*a, **k)))
    assert len(load_pipeline(path).stages) == 6
    assert checked == []
    # an edit is checked, and a bad one fails as before
    path.write_text(path.read_text().replace("size = 16", "size = 16\ncolour = 1", 1))
    with pytest.raises(SchemaError, match="colour"):
        load_pipeline(path)
    assert checked == ["pipeline"]


def test_a_toml_date_is_a_schema_error(tmp_path):
    """A value JSON cannot hold has no digest: the document is checked, and fails."""
    path = write_pipeline(tmp_path, PIPELINE.replace('workdir = "out"', "workdir = 2024-01-01"))
    with pytest.raises(SchemaError, match="workdir"):
        load_pipeline(path)


@pytest.mark.parametrize(
    ("edit", "error", "match"),
    [
        (
            lambda t: t.replace('mesh = "mesh.obj"\nmaterial = "towel"', 'mesh = "mesh.obj"'),
            SchemaError,
            "'material' is a required property",
        ),
        (lambda t: t.replace("size = 16", "size = 16\ncolour = 1", 1), SchemaError, "colour"),
        (lambda t: t.replace('mesh = "mesh.obj"', 'mesh = "none.obj"'), InputError, "not found"),
        (lambda t: t + "\n[render]\ninterp = 'bicubic'\n", InputError, "render.interp.*bicubic"),
        (lambda t: t.replace("size = 16", "size = 'big'", 1), SchemaError, "'big'"),
    ],
)
def test_bad_pipeline_files(tmp_path, edit, error, match):
    """Structure fails on load, values when the stages are built: both before anything runs."""
    with pytest.raises(error, match=match):
        run_plan(load_pipeline(write_pipeline(tmp_path, edit(PIPELINE))), STAGE_ADAPTERS)
    assert not (tmp_path / "out").exists()


def test_unknown_bound_material(tmp_path):
    text = PIPELINE.replace(
        'mesh = "mesh.obj"\nmaterial = "towel"', 'mesh = "mesh.obj"\nmaterial = "silk"'
    )
    with pytest.raises(InputError, match="'silk' is not defined"):
        load_pipeline(write_pipeline(tmp_path, text))


def test_not_toml(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text("schema = = 1")
    with pytest.raises(SchemaError, match="not valid TOML"):
        load_pipeline(p)


def test_a_bad_parameter_fails_before_anything_runs(tmp_path):
    path = write_pipeline(tmp_path)
    calls: list[str] = []
    runners = fake_runners(calls)

    def refuse(stage, plan):
        raise ParameterError("method", "expected one of pixel, quilt, hybrid")

    runners["synthesize"] = StageAdapter(build=refuse, run=runners["synthesize"].run)
    with pytest.raises(InputError, match=r"pipe.toml: materials.towel.synthesize.method: expected"):
        run_plan(load_pipeline(path), runners)
    assert calls == [] and not (tmp_path / "out").exists()


def _manifest_source(tmp_path: Path, n: int = 4) -> Path:
    """A pipeline reading a capture manifest of ``n`` (dummy) images; returns its path."""
    cap = tmp_path / "cap"
    cap.mkdir()
    images = []
    for i in range(n):
        (cap / f"img{i}.exr").write_bytes(bytes([i]) * 64)
        angles = {"theta_view": 0, "phi_view": 0, "theta_light": 10 * i, "phi_light": 0}
        images.append({"file": f"img{i}.exr", **angles})
    doc = {"schema": "hdt.capture/1", "colorspace": "ACEScg", "images": images}
    (cap / "capture.json").write_text(json.dumps(doc))
    towel_capture = '[materials.towel.capture]\nmaterial = "towel"\ngrid = "coarse"\nsize = 16\n'
    assert towel_capture in PIPELINE
    text = PIPELINE.replace(towel_capture, '[materials.towel]\nsource = "cap/capture.json"\n')
    return write_pipeline(tmp_path, text)


def test_a_changed_listed_image_reruns_ingest_and_everything_after(tmp_path):
    path = _manifest_source(tmp_path)
    first = run_plan(load_pipeline(path), fake_runners([]))
    assert first["ran"][0] == "towel/ingest" and len(first["ran"]) == 5
    calls: list[str] = []
    run_plan(load_pipeline(path), fake_runners(calls))
    assert calls == []  # an untouched tree reruns nothing
    (tmp_path / "cap" / "img2.exr").write_bytes(b"\x07" * 80)  # new pixels, new size
    run_plan(load_pipeline(path), fake_runners(calls))
    assert calls == ["towel/ingest", "towel/analyze", "towel/synthesize", "map", "render"]
    calls.clear()
    (tmp_path / "cap" / "img3.exr").unlink()  # a missing image reruns ingest (which names it)
    run_plan(load_pipeline(path), fake_runners(calls))
    assert calls[0] == "towel/ingest"


def test_a_malformed_manifest_is_refused_when_planning_naming_the_field(tmp_path):
    # planning reads the listed names without the full parse; a bad entry still gets it
    path = _manifest_source(tmp_path)
    manifest = tmp_path / "cap" / "capture.json"
    doc = json.loads(manifest.read_text())
    del doc["images"][1]["file"]
    manifest.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"images"):
        load_pipeline(path)


def test_watched_images_are_the_listed_files(tmp_path):
    path = _manifest_source(tmp_path, n=3)
    ingest = next(s for s in load_pipeline(path).stages if s.kind == "ingest")
    assert [Path(p) for p in ingest.watched] == [tmp_path / "cap" / f"img{i}.exr" for i in range(3)]
