"""The bad-input corpus (tests/data/bad/): every broken input is refused cleanly.

Each case of ``cases.json`` runs ``hdt ARGS`` on a fresh copy of the corpus and
must exit 2 with exactly one line ``error: ...`` on stderr naming the file and
the problem, no traceback, and leave the work folder exactly as it was (no
output, no hidden temporary). All cases run in-process through
``hdt_pipeline.cli.main.main`` (fast); one case of each family also runs as a
real ``hdt`` subprocess in the default run, and every case does in the slow run.

``hdt run`` (pipeline files) is written by the lead; until it exists its cases
go through ``hdt_pipeline.pipeline.config.load_pipeline``, whose InputError
text is what the CLI prints.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import pytest

from hdt_pipeline.capture import capture_store
from hdt_pipeline.cli.main import main
from hdt_pipeline.errors import InputError

BAD = Path(__file__).resolve().parent / "data" / "bad"
CASES: dict[str, dict] = json.loads((BAD / "cases.json").read_text())
#: files of the folder that the script does not write
NOT_GENERATED = {"make_corpus.py", "__pycache__"}
HAVE_RUN = importlib.util.find_spec("hdt_pipeline.cli.run") is not None
#: one case per family, run as a real subprocess in the default run
SUBPROCESS_SAMPLE = [
    "manifest_truncated",
    "images_truncated",
    "mesh_truncated",
    "scene_truncated",
    "asset_no_camera",
    "pipeline_unknown_material",
    "capture_unknown_material",
]


def _load_script():
    spec = importlib.util.spec_from_file_location("make_corpus", BAD / "make_corpus.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_corpus"] = module
    spec.loader.exec_module(module)
    return module


def test_corpus_is_what_the_script_writes(tmp_path):
    names = _load_script().write(tmp_path)
    checked_in = sorted(p.name for p in BAD.iterdir() if p.name not in NOT_GENERATED)
    assert checked_in == names
    for name in names:
        assert (BAD / name).read_bytes() == (tmp_path / name).read_bytes(), name


def test_corpus_is_big_and_small_enough():
    assert len(CASES) >= 25
    families = {c["args"][0] for c in CASES.values()}
    assert {"ingest", "map", "render", "run"} <= families
    inputs = [p for p in BAD.iterdir() if p.name not in (*NOT_GENERATED, "cases.json", "README.md")]
    assert all(p.stat().st_size <= 4096 for p in inputs)
    assert set(SUBPROCESS_SAMPLE) <= set(CASES)


@pytest.fixture(scope="module")
def valid_store(tmp_path_factory) -> Path:
    """A valid 8 px store on the coarse grid, for the cases whose store is fine."""
    return capture_store(tmp_path_factory.mktemp("valid") / "store.hdt", "towel", "coarse", 8)


def _workspace(tmp_path: Path, case: dict, valid_store: Path) -> tuple[list[str], Path]:
    """Copy the corpus (and the store if the case needs it); the case's arguments."""
    bad = tmp_path / "bad"
    shutil.copytree(BAD, bad, ignore=shutil.ignore_patterns(*NOT_GENERATED))
    out = tmp_path / "out"
    out.mkdir()
    store = tmp_path / "store.hdt"
    if any("{store}" in a for a in case["args"]):
        shutil.copytree(valid_store, store)
    return [a.format(bad=bad, store=store, out=out) for a in case["args"]], tmp_path


def _snapshot(root: Path) -> dict[str, int]:
    """Every path under ``root`` (hidden ones included) with its size (-1 for folders)."""
    return {
        str(p.relative_to(root)): (p.stat().st_size if p.is_file() else -1)
        for p in sorted(root.rglob("*"))
    }


def _run_in_process(args: list[str], capfd) -> tuple[int, str]:
    if args[0] == "run" and not HAVE_RUN:
        from hdt_pipeline.pipeline.config import load_pipeline

        try:
            load_pipeline(args[1])
        except InputError as exc:
            return exc.exit_code, f"error: {exc}\n"
        return 0, ""
    code = main(args)
    captured = capfd.readouterr()
    return code, captured.err


def _check(case: dict, code: int, err: str, before: dict, after: dict) -> None:
    lines = err.splitlines()
    assert code == 2, err
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err}"
    line = lines[0]
    assert line.startswith("error: "), line
    assert "Traceback" not in err and "internal error" not in err
    assert case["file"] in line, f"{case['file']!r} not named in {line!r}"
    assert case["expect"] in line, f"{case['expect']!r} not in {line!r}"
    assert after == before, "the failed command changed the work folder"


def _param(name: str, *marks):
    """A case as a parameter; a case with a known bug is a strict xfail naming the bug."""
    bug = CASES[name].get("known_bug")
    if bug:
        marks = (*marks, pytest.mark.xfail(reason=bug, strict=True))
    return pytest.param(name, marks=marks)


@pytest.mark.parametrize("name", [_param(n) for n in CASES])
def test_bad_input_in_process(name, tmp_path, valid_store, capfd):
    case = CASES[name]
    args, root = _workspace(tmp_path, case, valid_store)
    before = _snapshot(root)
    capfd.readouterr()
    code, err = _run_in_process(args, capfd)
    _check(case, code, err, before, _snapshot(root))


def _subprocess_params():
    runnable = [n for n in CASES if CASES[n]["args"][0] != "run" or HAVE_RUN]
    return [_param(n) if n in SUBPROCESS_SAMPLE else _param(n, pytest.mark.slow) for n in runnable]


@pytest.mark.parametrize("name", _subprocess_params())
def test_bad_input_cli(name, tmp_path, valid_store, hdt):
    case = CASES[name]
    args, root = _workspace(tmp_path, case, valid_store)
    before = _snapshot(root)
    proc = hdt(*args, cwd=tmp_path)
    _check(case, proc.returncode, proc.stderr, before, _snapshot(root))
    assert proc.stdout == ""
