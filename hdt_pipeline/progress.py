"""Progress reporting as a callback: the library never prints.

A stage takes ``progress: ProgressFn | None`` and calls it as
``progress(done, total, message)``; the CLI supplies a tqdm bar on stderr.
"""

from __future__ import annotations

from collections.abc import Callable

ProgressFn = Callable[[int, int, str], None]


def report(progress: ProgressFn | None, done: int, total: int, message: str = "") -> None:
    """Call ``progress`` if one was given."""
    if progress is not None:
        progress(done, total, message)
