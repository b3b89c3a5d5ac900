"""What a command gets besides its arguments: progress bars and the output mode."""

from __future__ import annotations

import dataclasses
import sys

from ..progress import ProgressFn


@dataclasses.dataclass
class Context:
    """Per-invocation CLI state.

    ``progress(label)`` returns a :data:`~hdt_pipeline.progress.ProgressFn` that
    drives a tqdm bar on stderr; the bar appears only when the work lasts more
    than a second, and only on a terminal. The bar (and tqdm) is created on the
    first report, and only on a terminal: a command that reports nothing (a
    cached ``hdt run``) or reports off a terminal never imports tqdm.
    """

    json: bool = False
    _bars: list = dataclasses.field(default_factory=list)

    def progress(self, label: str) -> ProgressFn:
        made = []

        def update(done: int, total: int, message: str = "") -> None:
            if not made:
                if not sys.stderr.isatty():  # tqdm would draw nothing (disable=None)
                    made.append(None)
                    return
                from tqdm import tqdm

                made.append(
                    tqdm(desc=label, total=0, delay=1.0, file=sys.stderr, disable=None, leave=False)
                )
                self._bars.append(made[0])
            bar = made[0]
            if bar is None:
                return
            if bar.total != total:
                bar.total = total
            bar.n = done
            if message:
                bar.set_postfix_str(message, refresh=False)
            bar.refresh()

        return update

    def info(self, message: str) -> None:
        """A human progress line on stderr (suppressed in --json mode)."""
        if not self.json:
            sys.stderr.write(message + "\n")

    def close(self) -> None:
        for bar in self._bars:
            bar.close()
        self._bars.clear()
