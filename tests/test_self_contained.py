"""The repository stands on its own: a clone with nothing beside it collects the suite."""

from __future__ import annotations

import os
import subprocess
import sys

from conftest import REPO

#: What a path out of the repo into the workplace's shared folder would look like (split so
#: that this file does not match itself).
OUTSIDE = ("..{}shared".format("/"), "shared{}data".format("/"))


def _git(*args: str, cwd=REPO) -> str:
    return subprocess.run(
        ["git", *args], cwd=cwd, capture_output=True, text=True, check=True
    ).stdout


def test_no_tracked_file_names_a_path_outside_the_repo():
    hits = []
    for name in _git("ls-files").splitlines():
        path = REPO / name
        if not path.is_file() or path.stat().st_size > 4 << 20:
            continue
        text = path.read_bytes().decode("utf-8", errors="ignore")
        hits += [f"{name}: {needle}" for needle in OUTSIDE if needle in text]
    assert hits == []


def test_a_fresh_clone_in_an_empty_folder_collects_the_suite(tmp_path):
    clone = tmp_path / "empty" / "hdt_pipeline"
    _git("clone", "--quiet", str(REPO), str(clone), cwd=tmp_path)
    assert sorted(p.name for p in clone.parent.iterdir()) == ["hdt_pipeline"]
    env = {**os.environ, "PYTHONPATH": str(clone), "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider"],
        cwd=clone,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert " collected" in done.stdout or "tests collected" in done.stdout, done.stdout[-500:]
    # the clone's own package was imported, not the checkout's
    probe = subprocess.run(
        [sys.executable, "-c", "import hdt_pipeline; print(hdt_pipeline.__file__)"],
        cwd=clone,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert probe.stdout.strip().startswith(str(clone))
