"""One exception hierarchy for the whole toolkit.

Every error a user can cause is an :class:`InputError` (or a subclass): it names
the file, the field and what was expected, and the CLI turns it into one line
``error: <file>: <problem>`` with exit code 2. Anything else that escapes is a
bug and exits 1.
"""

from __future__ import annotations

from typing import Any


class HdtError(Exception):
    """Base class of every error raised on purpose by hdt_pipeline."""

    exit_code = 1


class InputError(HdtError):
    """Bad input: a file, a field of it, or a parameter the user gave.

    Parameters
    ----------
    file : str or None
        The file (or command-line option, e.g. ``--condition``) the problem is in.
    problem : str
        What is wrong and what was expected, as one short clause.
    field : str or None
        The field, key or attribute inside ``file``.
    value : object
        The offending value, kept for callers (not printed unless in ``problem``).
    """

    exit_code = 2

    def __init__(
        self, file: str | None, problem: str, *, field: str | None = None, value: Any = None
    ) -> None:
        self.file = None if file is None else str(file)
        self.field = field
        self.problem = problem
        self.value = value
        super().__init__(self.__str__())

    def __str__(self) -> str:
        parts = [p for p in (self.file, self.field) if p]
        where = ": ".join(parts)
        return f"{where}: {self.problem}" if where else self.problem

    def __reduce__(self):
        """Picklable with its fields (a Dask worker raises it, the client re-raises it)."""
        return _restore, (type(self), dict(self.__dict__))


def _restore(cls: type[InputError], state: dict) -> InputError:
    """An :class:`InputError` (any subclass) rebuilt from its fields, for unpickling."""
    err = cls.__new__(cls)
    err.__dict__.update(state)
    Exception.__init__(err, str(err))
    return err


class ParameterError(InputError):
    """A parameter outside its documented range (raised by ``__post_init__`` and the stages).

    It names the parameter dataclass's field (``keep``, ``bake_size``), never a
    command-line flag or a pipeline key: the CLI shows the field as its flag
    (``error: --keep: ...``) and ``hdt run`` as the pipeline file's key
    (``error: demo.toml: materials.towel.analyze.keep: ...``).
    """

    def __init__(self, field: str, problem: str, *, value: Any = None) -> None:
        super().__init__(None, problem, field=field, value=value)


class SchemaError(InputError):
    """A JSON/TOML document that fails its schema."""


class StoreError(InputError):
    """A store that is missing, incomplete, corrupt or lacks a required group."""


class ImageError(InputError):
    """An image that cannot be read or holds values the pipeline cannot take."""


class MeshError(InputError):
    """A mesh or USD scene that cannot be used."""


class FormatError(InputError):
    """A measured-data file or archive whose layout is wrong: signature, truncation, counts."""


class ComputeError(InputError):
    """Work the compute engine could not do: a task that lost more workers than the
    scheduler retries, or a scheduler that cannot be reached (``file``: the scheduler)."""


class NotImplementedStage(HdtError):
    """A stage or option that exists in the interface but not yet in the code."""

    exit_code = 2
