"""One atomic write for every writer: temporaries, replacement, dead writers' leftovers."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from hdt_pipeline import atomic


def _dead_pid() -> int:
    proc = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    return int(proc.stdout)


def test_a_failed_write_leaves_the_previous_file_and_no_temporary(tmp_path):
    target = tmp_path / "a.usda"
    atomic.write_bytes(target, b"first")
    with pytest.raises(RuntimeError), atomic.writing(target) as tmp:
        assert tmp.suffix == ".usda" and tmp.name.startswith(".a.usda.tmp-")
        tmp.write_bytes(b"half")
        raise RuntimeError("killed")
    assert target.read_bytes() == b"first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.usda"]


def test_a_folder_replaces_the_previous_folder_whole(tmp_path):
    target = tmp_path / "s.hdt"
    for content in ("old", "new"):
        with atomic.writing(target, folder=True) as tmp:
            (tmp / content).write_text(content)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.hdt"]
    assert [p.name for p in target.iterdir()] == ["new"]


def test_leftovers_of_dead_writers_are_removed_live_ones_kept(tmp_path):
    target = tmp_path / "s.hdt"
    dead = tmp_path / f".s.hdt.tmp-{_dead_pid()}-0badc0de.hdt"
    moved = tmp_path / f".s.hdt.old-{_dead_pid()}-0badc0de.hdt"
    live = tmp_path / f".s.hdt.tmp-{os.getppid()}-12345678.hdt"
    other = tmp_path / ".s.hdt2.tmp-1-abc"
    for p in (dead, moved, live, other):
        p.mkdir()
    assert atomic.stale_siblings(target) == sorted([dead, moved, live])
    fresh = atomic.temp_sibling(target)
    assert not dead.exists() and not moved.exists()
    assert live.exists() and other.exists()
    assert fresh.name.startswith(f".s.hdt.tmp-{os.getpid()}-") and not fresh.exists()


def test_files_in_a_folder_being_written_go_in_place(tmp_path, monkeypatch):
    target = tmp_path / "cap"
    scanned = []
    monkeypatch.setattr(atomic, "stale_siblings", lambda t: scanned.append(t) or [])
    with atomic.writing(target, folder=True) as tmp:
        with atomic.writing(tmp / "a.exr", in_place=True) as f:
            assert f == tmp / "a.exr"
            f.write_bytes(b"a")
        with pytest.raises(RuntimeError), atomic.writing(tmp / "b.exr", in_place=True) as f:
            f.write_bytes(b"half")
            raise RuntimeError("killed")
    assert [p.name for p in target.iterdir()] == ["a.exr"]
    assert scanned == [target]  # the folder's own sibling scan only, none per file
