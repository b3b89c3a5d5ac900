"""``hdt bench`` is a thin entry point into the repository's ``benchmarks`` package;
the core package holds no benchmark code and installs nothing at run time."""

from __future__ import annotations

import importlib.util
import json
import sys
import tomllib
import types

from conftest import REPO

import benchmarks
from hdt_pipeline.cli.main import main


def test_hdt_bench_runs_a_stage_through_the_entry_point(hdt, tmp_path):
    proc = hdt("bench", "store", "--quick", "--json", "--workdir", tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (result,) = json.loads(proc.stdout)["results"]
    assert result["stage"] == "store"
    assert result["tables"][0]["title"].startswith("Store layouts: 512 conditions")
    assert len(result["checks"]) == 4
    assert result["tables"][2]["title"].startswith("Scattered conditions of 512")
    assert (tmp_path / "store" / "layout0.zarr").is_dir()  # --workdir reached the benchmark


def test_hdt_bench_help_lists_its_options(hdt):
    proc = hdt("bench", "--help")
    assert proc.returncode == 0
    for option in ("STAGE", "--quick", "--json", "--markdown", "--workdir"):
        assert option in proc.stdout


def test_the_benchmarks_come_from_the_repository():
    assert benchmarks.__file__ == str(REPO / "benchmarks" / "__init__.py")
    assert set(benchmarks.BENCHMARKS) >= {"store", "ingest", "analyze", "synthesize", "render"}
    assert all(m.startswith("benchmarks.") for m in benchmarks.BENCHMARKS.values())


def test_the_core_package_holds_no_benchmark_code():
    assert importlib.util.find_spec("hdt_pipeline.bench") is None
    importers = [
        str(p.relative_to(REPO))
        for p in (REPO / "hdt_pipeline").rglob("*.py")
        if "import benchmarks" in p.read_text() or "from benchmarks" in p.read_text()
    ]
    assert importers == []


def test_without_the_benchmarks_hdt_bench_says_how_to_get_them(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "benchmarks", None)  # what a wheel install sees
    assert main(["bench", "store", "--quick"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: hdt bench: ")
    assert "pip install -e '.[bench]'" in err


def test_another_package_named_benchmarks_is_refused(monkeypatch, capsys):
    other = types.ModuleType("benchmarks")
    other.__file__ = "/elsewhere/benchmarks/__init__.py"
    monkeypatch.setitem(sys.modules, "benchmarks", other)
    assert main(["bench", "store", "--quick"]) == 2
    err = capsys.readouterr().err
    assert "/elsewhere/benchmarks/__init__.py" in err and "another package" in err


def test_the_peers_are_an_extra_and_the_wheel_ships_only_the_core():
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text())
    bench = pyproject["project"]["optional-dependencies"]["bench"]
    assert {d.split("=")[0].split(">")[0] for d in bench} == {"resynthesizer", "pillow"}
    assert pyproject["tool"]["hatch"]["build"]["targets"]["wheel"]["packages"] == ["hdt_pipeline"]
