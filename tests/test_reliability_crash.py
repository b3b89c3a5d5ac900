"""Crash safety: a stage killed with SIGKILL leaves the previous valid store or none.

A stage runs as a real ``hdt`` subprocess and is killed at chosen moments:
when its hidden temporary appears (it is writing), or after a fraction of the
time an uninterrupted run takes. Afterwards the store must be byte for byte
the previous version (``hdt check`` exit 0) or absent (``hdt check`` exit 2,
"no store here ... unfinished temporary"), and the next run must complete and
pass ``hdt check``. The default run has one fast case (ingest killed while
writing, no previous store); the slow run kills ingest and analyze at several
points with a previous version in place.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from hdt_pipeline.capture.writer import condition_filename
from hdt_pipeline.grids import grid
from hdt_pipeline.images import write_image
from hdt_pipeline.store import read_group

#: the killed ingest: 3,025 images of 32 x 32 (about two seconds of writing)
GRID, SIZE = "medium", 32
POLL = 0.002


def bonn_folder(folder: Path, seed: int) -> Path:
    """A folder of Bonn-named images of every condition of GRID (one image, copied)."""
    folder.mkdir(parents=True)
    first = folder / "first.exr"
    pixels = np.random.default_rng(seed).random((SIZE, SIZE, 3), dtype=np.float32)
    write_image(first, pixels, "ACEScg", "half")
    for c in np.degrees(grid(GRID).conditions):
        os.link(first, folder / condition_filename(*c, "exr"))
    first.unlink()
    return folder


def ingest_args(source: Path, store: Path) -> list[str]:
    return ["ingest", str(source), "--colorspace", "ACEScg", "--out", str(store)]


def temporaries(target: Path) -> list[Path]:
    """The hidden temporaries a write of ``target`` leaves beside it."""
    return sorted(target.parent.glob(f".{target.name}.tmp-*"))


def digest(path: Path) -> dict[str, str] | None:
    """sha256 of every file under ``path`` (None when absent): a store version's identity."""
    if not path.exists():
        return None
    return {
        str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(path.rglob("*"))
        if p.is_file()
    }


@dataclasses.dataclass(frozen=True)
class Killed:
    """What :func:`kill_when` saw: whether the process was still running, and its stderr."""

    running: bool
    stderr: str


def kill_when(args: list[str], when: float | Callable[[], bool], timeout: float = 120.0) -> Killed:
    """Start ``hdt ARGS``; SIGKILL it after ``when`` seconds or once ``when()`` is true.

    ``running`` is False when the process had already exited (e.g. a point after its end).
    """
    with tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(
            [sys.executable, "-m", "hdt_pipeline.cli.main", *args],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=err,
        )
        try:
            start = time.perf_counter()
            while proc.poll() is None and time.perf_counter() - start < timeout:
                if when() if callable(when) else time.perf_counter() - start >= when:
                    break
                time.sleep(POLL)
            running = proc.poll() is None
            proc.kill()
        finally:
            proc.wait()
        err.seek(0)
        return Killed(running, err.read())


def timed(hdt, *args) -> float:
    """Run ``hdt ARGS`` to completion (must succeed); its wall time in seconds."""
    t0 = time.perf_counter()
    proc = hdt(*args)
    assert proc.returncode == 0, proc.stderr
    return time.perf_counter() - t0


def assert_check(hdt, store: Path, ok: bool) -> None:
    proc = hdt("check", store)
    if ok:
        assert proc.returncode == 0, proc.stderr
    else:
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.splitlines()
        assert len(lines) == 1 and "no store here" in lines[0], proc.stderr
        assert "unfinished temporary" in lines[0], proc.stderr


def test_ingest_killed_while_writing_leaves_no_store(tmp_path, hdt):
    source = bonn_folder(tmp_path / "capture", seed=0)
    store = tmp_path / "s.hdt"
    killed = kill_when(ingest_args(source, store), lambda: bool(temporaries(store)))
    assert killed.running, f"ingest ended before it could be killed:\n{killed.stderr}"
    assert not store.exists(), killed.stderr
    assert temporaries(store), f"the killed run's temporary should still be there:\n{killed.stderr}"
    assert_check(hdt, store, ok=False)
    # the next run completes, removes the stale temporary and passes the check
    timed(hdt, *ingest_args(source, store))
    assert_check(hdt, store, ok=True)
    assert temporaries(store) == []


@pytest.mark.slow
def test_ingest_killed_at_several_points_keeps_the_previous_store(tmp_path, hdt):
    old = bonn_folder(tmp_path / "old", seed=0)
    new = bonn_folder(tmp_path / "new", seed=1)
    store = tmp_path / "s.hdt"
    seconds = timed(hdt, *ingest_args(old, store))
    previous = digest(store)
    points: list[float | Callable[[], bool]] = [
        lambda: bool(temporaries(store)),
        0.1 * seconds,
        0.5 * seconds,
        0.9 * seconds,
    ]
    mid_write = 0
    for when in points:
        killed = kill_when(ingest_args(new, store), when).running
        now = digest(store)
        if now == previous:
            mid_write += killed and bool(temporaries(store))
        else:
            if now is None:  # killed between the two renames of the commit: absent
                assert_check(hdt, store, ok=False)
            else:  # killed after the commit: the new version, complete
                assert not temporaries(store)
                assert_check(hdt, store, ok=True)
                shutil.rmtree(store)
            timed(hdt, *ingest_args(old, store))
            assert digest(store) == previous
        assert_check(hdt, store, ok=True)
    assert mid_write >= 2, "too few kills landed while the new store was being written"
    timed(hdt, *ingest_args(new, store))
    assert_check(hdt, store, ok=True)
    assert digest(store) != previous and temporaries(store) == []


@pytest.mark.slow
def test_analyze_killed_at_several_points_keeps_the_previous_analysis(tmp_path, hdt):
    store = tmp_path / "s.hdt"
    timed(hdt, *ingest_args(bonn_folder(tmp_path / "capture", seed=0), store))
    base = digest(store)
    analysis = store / "analysis"

    def analysis_tmp() -> bool:
        return bool(list(store.glob(".analysis.tmp-*")))

    # no previous analysis: killed while writing, the store is as ingested
    assert kill_when(["analyze", str(store), "--keep", "100"], analysis_tmp).running
    assert {k: v for k, v in digest(store).items() if not k.startswith(".")} == base
    assert not analysis.exists()
    assert_check(hdt, store, ok=True)
    seconds = timed(hdt, "analyze", store, "--keep", "100")
    _, attrs = read_group(store, "analysis")
    previous = digest(analysis)
    mid_write = 0
    for when in (analysis_tmp, 0.3 * seconds, 0.6 * seconds, 0.9 * seconds):
        killed = kill_when(["analyze", str(store), "--keep", "200"], when).running
        now = digest(analysis)
        if now == previous:
            mid_write += killed
        else:
            if now is not None:  # killed after the commit: the new analysis, complete
                assert read_group(store, "analysis")[1]["keep"] == 200 != attrs["keep"]
            timed(hdt, "analyze", store, "--keep", "100")
            previous = digest(analysis)
        assert_check(hdt, store, ok=True)
    assert mid_write >= 2
    timed(hdt, "analyze", store, "--keep", "200")
    assert_check(hdt, store, ok=True)
