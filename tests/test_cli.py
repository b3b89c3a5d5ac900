"""The hdt command line: registry, exit codes, one-line errors, --json."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import types

import pytest

from hdt_pipeline.cli import main as cli
from hdt_pipeline.errors import ImageError


def test_every_registered_command_has_help(capsys):
    for name in cli.COMMANDS:
        with pytest.raises(SystemExit) as exc:
            cli.main([name, "--help"])
        assert exc.value.code == 0
        assert "--json" in capsys.readouterr().out


def test_missing_stage_module_says_not_implemented(monkeypatch, capsys):
    monkeypatch.setitem(cli.COMMANDS, "future", ("hdt_pipeline.cli._no_such_stage", "later"))
    assert cli.main(["future"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "error: hdt future: this stage is not implemented yet"


def _fake_command(monkeypatch, run):
    mod = types.ModuleType("hdt_pipeline.cli._fake")
    mod.add_arguments = lambda p: p.add_argument("path")
    mod.run = run
    monkeypatch.setitem(sys.modules, "hdt_pipeline.cli._fake", mod)
    monkeypatch.setitem(cli.COMMANDS, "fake", ("hdt_pipeline.cli._fake", "test"))


def test_input_error_is_one_line_exit_2(monkeypatch, capsys):
    def run(args, ctx):
        raise ImageError(args.path, "expected 3 channels, got 4", field="channels")

    _fake_command(monkeypatch, run)
    assert cli.main(["fake", "img.exr"]) == 2
    captured = capsys.readouterr()
    assert captured.err == "error: img.exr: channels: expected 3 channels, got 4\n"
    assert captured.out == ""


def test_internal_error_exit_1_without_traceback(monkeypatch, capsys):
    monkeypatch.delenv("HDT_DEBUG", raising=False)

    def run(args, ctx):
        raise ZeroDivisionError("boom")

    _fake_command(monkeypatch, run)
    assert cli.main(["fake", "x"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("internal error: ZeroDivisionError: boom")
    assert "Traceback" not in err


def test_json_summary_on_stdout(monkeypatch, capsys):
    _fake_command(monkeypatch, lambda args, ctx: {"path": args.path, "n": 3})
    assert cli.main(["fake", "a", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"n": 3, "path": "a"}


def test_usage_error_is_one_line_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["check"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: hdt check:")


def test_subprocess_check_on_missing_store(hdt, tmp_path):
    proc = hdt("check", tmp_path / "none.hdt")
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"error: {tmp_path / 'none.hdt'}: no store here"


#: A module object whose deletion (the interpreter's finalization) writes a line, then a
#: command run by ``main`` as the program or with explicit arguments, and an exit handler
#: writing how often the oldest generation is collected.
FINALIZED = """
import atexit, gc, os, sys
class Noisy:
    def __del__(self, write=os.write):
        write(1, b"finalized\\n")
keep = Noisy()
from hdt_pipeline.cli.main import main
atexit.register(lambda: os.write(1, f"handler {{gc.get_threshold()[2]}}\\n".encode()))
sys.argv = ["hdt", "check", "missing.hdt"]
code = {call}
sys.exit(code)
"""


@pytest.mark.parametrize(
    ("call", "lines"),
    [("main()", ["handler 100"]), ("main(sys.argv[1:])", ["handler 10", "finalized"])],
    ids=["program", "arguments"],
)
def test_the_program_ends_without_finalization(tmp_path, call, lines):
    """Run as the program, ``hdt`` collects its oldest generation less often and skips the
    interpreter's finalization once the exit handlers ran, keeping the command's exit code;
    called with arguments it changes neither."""
    proc = subprocess.run(
        [sys.executable, "-c", FINALIZED.format(call=call)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    assert proc.returncode == 2
    assert proc.stdout.splitlines() == lines
    assert proc.stderr.startswith("error: ")
