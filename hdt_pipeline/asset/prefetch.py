"""Open an asset's USD stage ahead, in a thread, while a command imports its modules.

pxr releases the interpreter lock while it parses, so a text ``.usda`` of a big mesh
(1.5 s of CPU for 200k triangles) is parsed while ``hdt render`` or ``hdt bake`` imports
numba, zarr and the rest (:func:`prefetch`, called before those imports). The next
:func:`~.reader.read_asset` of that path waits for the thread (:func:`prefetched`) and
opens the stage as it always does, finding its layers in pxr's layer registry, held by
the stage opened ahead until then: a failed open ahead is simply repeated there, and
reported there. This module imports only the standard library (and pxr when called).
"""

from __future__ import annotations

import contextlib
import threading
from pathlib import Path

#: resolved asset path -> the thread opening its stage and the stage, once open
_AHEAD: dict[Path, tuple[threading.Thread, list]] = {}


def prefetch(path: str | Path) -> None:
    """Start opening the USD stage of ``path`` (an existing file) in a thread."""
    path = Path(path).resolve()
    if not path.is_file() or path in _AHEAD:
        return
    # every pxr module the reader uses is loaded here, in the calling thread: a pxr library
    # loaded in the thread would take the interpreter lock in its static initialisers while
    # holding the dynamic loader's, and deadlock with an import in this thread
    from pxr import Usd, UsdGeom, UsdLux, UsdShade  # noqa: F401

    opened: list = []

    def open_stage() -> None:
        with contextlib.suppress(Exception):  # read_asset opens it again and reports it
            opened.append(Usd.Stage.Open(str(path)))

    # not a daemon: a command that fails before reading the asset waits for the parse at
    # exit, instead of running pxr's static destructors under it
    thread = threading.Thread(target=open_stage, name="hdt-usd-open")
    _AHEAD[path] = (thread, opened)
    thread.start()


def opening(path: str | Path) -> bool:
    """Whether the stage of ``path`` is being opened ahead still (the caller may do other
    work meanwhile: :func:`prefetched` would wait)."""
    ahead = _AHEAD.get(Path(path).resolve())
    return ahead is not None and ahead[0].is_alive()


def prefetched(path: str | Path) -> list:
    """Wait for the stage of ``path`` opened ahead, if any, and hand it over: a list of the
    stage (empty: none, or its open failed); keep it until the stage is opened again."""
    ahead = _AHEAD.pop(Path(path).resolve(), None)
    if ahead is None:
        return []
    ahead[0].join()
    return ahead[1]
