"""Frozen parameter dataclasses: each field's help, range and choices declared once.

A stage's parameters are a frozen dataclass whose fields are made with
:func:`param`: the default, a one-line help, and the limits (``lo``/``hi``,
``integer``, ``lo_open``) or the ``choices`` (a tuple, or a
:class:`~hdt_pipeline.registry.Registry` for method names). Everything else is
derived from that one declaration:

- validation: ``__post_init__`` calls :func:`validate_fields` (plus the few
  cross-field checks written by hand), which raises
  :class:`~hdt_pipeline.errors.ParameterError` naming the field;
- documentation: :func:`parameters` (the class decorator) appends an
  ``Attributes`` section listing every field's type, range, default and help;
- the command line: :mod:`hdt_pipeline.cli.options` turns the fields into
  argparse options (``flag`` and ``metavar`` when the option's spelling differs
  from the field's).

The field's type comes from its annotation (``int``, ``float``, ``str``,
``bool``, optionally ``| None``); a field whose default is None also takes None.
This module imports nothing heavy: command modules import parameter classes to
build their options.
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
import types
import typing
from collections.abc import Collection
from functools import cache
from typing import Any

from .errors import ParameterError

#: Largest side of an image or tile any stage makes (ingest resampling, synthesis, render).
MAX_SIZE = 16384
#: Largest seed of the stages that draw from numpy's default generator (capture, synthesis).
MAX_SEED = 2**63 - 1
#: The key of a field's :class:`Param` in ``dataclasses.Field.metadata``.
PARAM = "hdt.param"


@dataclasses.dataclass(frozen=True)
class Param:
    """What one field of a parameter dataclass declares (its ``metadata[PARAM]``).

    Attributes
    ----------
    help : one line: what the field does (``--help``, the docstring)
    notes : more text for the docstring only (how, why, units)
    lo, hi : inclusive limits (None: unbounded); ``lo_open`` makes ``lo`` exclusive
    integer : the value must be integral
    choices : allowed values (a tuple, or a Registry's names), None: any
    flag : the command-line option when it is not ``--field-name``
    metavar : the option's value placeholder in ``--help``
    cli : False when the command writes the option by hand (or has none)
    """

    help: str
    notes: str = ""
    lo: float | None = None
    hi: float | None = None
    integer: bool = False
    lo_open: bool = False
    choices: Collection[Any] | None = None
    flag: str | None = None
    metavar: str | None = None
    cli: bool = True

    def range_text(self) -> str:
        """The documented range: ``[1, 16384]``, ``(0, 179]``, ``>= 0`` or ``""``."""
        if self.lo is None and self.hi is None:
            return ""
        if self.hi is None:
            return f"{'>' if self.lo_open else '>='} {_number(self.lo)}"
        if self.lo is None:
            return f"<= {_number(self.hi)}"
        return f"{'(' if self.lo_open else '['}{_number(self.lo)}, {_number(self.hi)}]"


def _number(v: float) -> str:
    if float(v).is_integer() and abs(v) >= 2**20 and (int(v) + 1) & int(v) == 0:
        return f"2**{int(v).bit_length()} - 1"  # 2**63 - 1 and the like
    return f"{v:g}" if not float(v).is_integer() else str(int(v))


def param(default: Any = dataclasses.MISSING, help: str = "", **spec: Any) -> Any:
    """A dataclass field with its :class:`Param` (``help`` and the keywords of Param)."""
    return dataclasses.field(default=default, metadata={PARAM: Param(help, **spec)})


def spec_of(field: dataclasses.Field) -> Param:
    """The :class:`Param` of a field made by :func:`param`."""
    return field.metadata[PARAM]


@cache
def field_types(cls: type) -> dict[str, tuple[Any, bool]]:
    """Field name -> (base type, accepts None) from the class's annotations."""
    hints = typing.get_type_hints(cls)
    out = {}
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        args = typing.get_args(hint) if isinstance(hint, types.UnionType) else ()
        base = [a for a in args if a is not type(None)] if args else [hint]
        out[f.name] = (base[0] if len(base) == 1 else object, type(None) in args)
    return out


def validate_fields(obj: Any) -> None:
    """Check every field of a parameter dataclass against its :class:`Param`.

    Raises
    ------
    ParameterError : on the first field out of its type, range or choices.
    """
    kinds = field_types(type(obj))
    for f in dataclasses.fields(obj):
        spec = spec_of(f)
        value = getattr(obj, f.name)
        kind, nullable = kinds[f.name]
        if value is None and nullable:
            continue
        if kind is bool:
            if not isinstance(value, bool):
                raise ParameterError(f.name, f"expected true or false, got {value!r}", value=value)
        elif kind in (int, float):
            check_range(f.name, value, spec.lo, spec.hi, integer=spec.integer, lo_open=spec.lo_open)
        if spec.choices is not None:
            check_choice(f.name, value, spec.choices)


def parameters(cls: type) -> type:
    """Class decorator: a frozen dataclass whose docstring lists its fields' metadata."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    cls.__doc__ = (cls.__doc__ or "").rstrip() + "\n\n" + attributes_doc(cls)
    return cls


_INDENT = " " * 8


def _wrap(text: str) -> list[str]:
    return textwrap.wrap(text, 88, initial_indent=_INDENT, subsequent_indent=_INDENT)


def attributes_doc(cls: type) -> str:
    """The numpydoc ``Attributes`` section of a parameter dataclass, from its metadata."""
    kinds = field_types(cls)
    lines = ["    Attributes", "    ----------"]
    for f in dataclasses.fields(cls):
        spec = spec_of(f)
        kind, nullable = kinds[f.name]
        head = [kind.__name__ if kind in (int, float, str, bool) else str(f.type)]
        if spec.choices is not None:
            head = [" | ".join(repr(c) for c in spec.choices)]
        if spec.range_text():
            head.append(spec.range_text())
        if nullable:
            head.append("or None")
        if f.default is not dataclasses.MISSING:
            head.append(f"default {f.default!r}")
        lines.append(f"    {f.name} : {', '.join(head)}")
        lines.extend(_wrap(spec.help))
        if spec.notes:
            lines.extend(_INDENT + line for line in spec.notes.strip().splitlines())
    return "\n".join(lines) + "\n"


def check_range(
    name: str,
    value: float,
    lo: float | None = None,
    hi: float | None = None,
    *,
    integer: bool = False,
    lo_open: bool = False,
) -> None:
    """Raise :class:`ParameterError` unless ``lo <= value <= hi`` (finite, int if asked)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(name, f"expected a number, got {value!r}", value=value)
    if integer and not float(value).is_integer():
        raise ParameterError(name, f"expected an integer, got {value!r}", value=value)
    if not math.isfinite(value):
        raise ParameterError(name, f"expected a finite number, got {value!r}", value=value)
    bad_lo = lo is not None and (value <= lo if lo_open else value < lo)
    bad_hi = hi is not None and value > hi
    if bad_lo or bad_hi:
        lo_txt = "-inf" if lo is None else f"{lo:g}"
        hi_txt = "inf" if hi is None else f"{hi:g}"
        bracket = "(" if lo_open else "["
        raise ParameterError(
            name, f"expected a value in {bracket}{lo_txt}, {hi_txt}], got {value!r}", value=value
        )


def check_choice(name: str, value: Any, choices: Collection[Any]) -> None:
    """Raise :class:`ParameterError` unless ``value`` is one of ``choices``."""
    try:
        known = value in choices
    except TypeError:  # unhashable: a list where a name belongs
        known = False
    if not known:
        allowed = ", ".join(str(c) for c in choices)
        raise ParameterError(name, f"expected one of {allowed}, got {value!r}", value=value)


def as_dict(params: Any) -> dict:
    """Plain JSON-ready dict of a parameter dataclass (for provenance and hashes)."""
    return dataclasses.asdict(params)
