"""One way to write any file or folder atomically, and one clean-up of what a killed write left.

Every writer of the package (store, groups, USD layers, textures, images, exports,
packages, the pipeline runner's state) writes into a hidden temporary sibling of
its target and renames it into place only when the content is complete:

``.NAME.tmp-PID-XXXXXXXX.SUFFIX``
    the write in progress (the target's suffix is kept: OpenImageIO and USD pick
    the format by it);
``.NAME.old-PID-XXXXXXXX.SUFFIX``
    a previous version moved aside during the final rename of a folder, deleted
    right after.

A process killed at any point leaves the previous version or none, plus at most
one such sibling. :func:`temp_sibling` removes the siblings of a target that were
left by processes no longer running before it hands out a new one, and
:func:`stale_siblings` lists them (``hdt check`` reports them).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path

TMP_TAG = ".tmp-"
OLD_TAG = ".old-"
_SIBLING = re.compile(r"\.(tmp|old)-(\d+)-[0-9a-f]{1,32}")


def _sibling(target: Path, tag: str) -> Path:
    return target.parent / f".{target.name}{tag}{os.getpid()}-{uuid.uuid4().hex[:8]}{target.suffix}"


def stale_siblings(target: str | Path) -> list[Path]:
    """Hidden temporaries and moved-aside versions of ``target`` left beside it, sorted."""
    target = Path(target)
    prefix = f".{target.name}"
    out = []
    for p in target.parent.glob(f"{prefix}.*"):
        rest = p.name[len(prefix) :]
        if rest.startswith((TMP_TAG, OLD_TAG)):
            out.append(p)
    return sorted(out)


def _writer_alive(path: Path, prefix: str) -> bool:
    """True when the process named in the sibling's name is still running (not this one)."""
    m = _SIBLING.match(path.name[len(prefix) :])
    if m is None:
        return False
    pid = int(m.group(2))
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove(path: Path) -> None:
    """Delete a file or a folder tree; a missing path is fine."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def temp_sibling(target: str | Path) -> Path:
    """A fresh hidden temporary path beside ``target``; stale ones of dead writers go first."""
    target = Path(target)
    prefix = f".{target.name}"
    for stale in stale_siblings(target):
        if not _writer_alive(stale, prefix):
            remove(stale)
    return _sibling(target, TMP_TAG)


def replace(tmp: Path, target: Path) -> None:
    """Move ``tmp`` onto ``target``; a folder target is moved aside first, then deleted."""
    target = Path(target)
    old = None
    if target.is_dir() and not target.is_symlink():
        old = _sibling(target, OLD_TAG)
        os.replace(target, old)
    os.replace(tmp, target)
    if old is not None:
        remove(old)


@contextlib.contextmanager
def writing(target: str | Path, *, folder: bool = False, in_place: bool = False) -> Iterator[Path]:
    """Write ``target`` through a temporary sibling: ``with writing(t) as tmp: <write tmp>``.

    The parent folder is created; with ``folder=True`` the temporary is created as
    an empty folder. On a normal exit the temporary replaces ``target``; on an
    exception it is removed and ``target`` is left as it was.

    ``in_place=True`` is for a file inside the temporary folder of an enclosing
    ``writing(folder=True)``, whose final rename is the atomic step: the file is
    written as ``target`` itself (removed on an exception), and the folder is not
    scanned for stale siblings, which for thousands of files in one folder cost
    time quadratic in their number.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    if in_place:
        try:
            yield target
        except BaseException:
            remove(target)
            raise
        return
    tmp = temp_sibling(target)
    if folder:
        tmp.mkdir()
    try:
        yield tmp
        replace(tmp, target)
    finally:
        if tmp.exists() or tmp.is_symlink():
            remove(tmp)


def write_bytes(target: str | Path, data: bytes) -> Path:
    """Write a whole file atomically; returns its path."""
    with writing(target) as tmp:
        tmp.write_bytes(data)
    return Path(target)
