"""Command-line options made from a parameter dataclass's fields, and errors shown as flags.

:func:`add_options` adds one option per field of a parameter dataclass
(:mod:`hdt_pipeline.params`): ``--field-name`` (or the field's ``flag``), its
type, choices and metavar, booleans as flags, and a help line with the
default and range, all from the field's metadata. An option not given stays
None, so :func:`build` passes only what the user typed and the dataclass's own
default applies: no default is written twice. Vector fields
(``tuple[float, float, float]``) take ``X,Y,Z``. Choices are shown, not
enforced by argparse: the dataclass checks them, so a bad name gets the same
``error: --method: expected one of ...`` line as any other bad value.

A :class:`~hdt_pipeline.errors.ParameterError` names a field; :func:`describe`
shows it as the command's flag (``error: --keep: ...``). The field -> flag map
of a command is recorded once, by :func:`record_flags`, from its parser.
"""

from __future__ import annotations

import argparse
import dataclasses
import typing
from typing import Any

from ..errors import HdtError, InputError
from ..params import field_types, spec_of
from ..registry import Registry
from .args import floats

#: Namespace key of a command's field -> flag map.
FLAGS = "_hdt_flags"


def flag(f: dataclasses.Field) -> str:
    """The command-line option of a field: its ``flag``, else ``--field-name``."""
    return spec_of(f).flag or "--" + f.name.replace("_", "-")


def field_help(cls: type, name: str) -> str:
    """The help of field ``name`` of ``cls``, for an option the command writes by hand."""
    return _help(next(f for f in dataclasses.fields(cls) if f.name == name))


def _vector_length(kind: Any) -> int | None:
    """n for ``tuple[float, ...n]``, else None."""
    args = typing.get_args(kind)
    if typing.get_origin(kind) is tuple and args and all(a is float for a in args):
        return len(args)
    return None


def _shown(value: Any) -> str:
    if isinstance(value, tuple):
        return ",".join(f"{v:g}" for v in value)
    return str(value)


def _metavar(choices: Any, length: int | None) -> str | None:
    """``{a,b,c}`` for a choice (the dataclass checks it: one message everywhere), ``X,Y,Z``."""
    if choices is not None:
        return "{" + ",".join(str(c) for c in choices) + "}"
    return "X,Y,Z" if length == 3 else None


def _help(f: dataclasses.Field) -> str:
    spec = spec_of(f)
    parts = [spec.help]
    if isinstance(spec.choices, Registry):
        parts.append("; ".join(f"{n}: {s.summary}" for n, s in spec.choices.items()))
    extra = []
    if f.default not in (dataclasses.MISSING, None) and not isinstance(f.default, bool):
        extra.append(f"default: {_shown(f.default)}")
    if spec.range_text():
        extra.append(f"range {spec.range_text()}")
    text = "; ".join(parts) + (f" ({'; '.join(extra)})" if extra else "")
    return text.replace("%", "%%")


def add_options(
    p: argparse.ArgumentParser, cls: type, *, exclusive: tuple[tuple[str, ...], ...] = ()
) -> None:
    """Add the options of every field of ``cls`` whose metadata has ``cli`` set.

    ``exclusive`` : groups of field names at most one of which may be given.
    """
    kinds = field_types(cls)
    groups = {}
    for names in exclusive:
        group = p.add_mutually_exclusive_group()
        groups.update(dict.fromkeys(names, group))
    flags = dict(p.get_default(FLAGS) or {})
    for f in dataclasses.fields(cls):
        spec, option = spec_of(f), flag(f)
        flags[f.name] = option
        if not spec.cli:
            continue
        kind = kinds[f.name][0]
        kw: dict[str, Any] = {"dest": f.name, "default": None, "help": _help(f)}
        if kind is bool:
            kw["action"] = "store_true"
        else:
            length = _vector_length(kind)
            kw["type"] = str if length else kind
            kw["metavar"] = spec.metavar or _metavar(spec.choices, length)
            kw["required"] = f.default is dataclasses.MISSING
        groups.get(f.name, p).add_argument(option, **kw)
    p.set_defaults(**{FLAGS: flags})


def build(cls: type, args: argparse.Namespace, **given: Any) -> Any:
    """The ``cls`` of the options the user gave (plus ``given``); the rest keep their defaults."""
    kinds = field_types(cls)
    values = dict(given)
    for f in dataclasses.fields(cls):
        value = getattr(args, f.name, None)
        if not spec_of(f).cli or value is None or f.name in given:
            continue
        length = _vector_length(kinds[f.name][0])
        values[f.name] = floats(flag(f), value, length) if length else value
    return cls(**values)


def record_flags(p: argparse.ArgumentParser) -> None:
    """Record the command's field -> flag map: the dataclass fields' and every option's dest."""
    flags = {a.dest: a.option_strings[0] for a in p._actions if a.option_strings}
    p.set_defaults(**{FLAGS: {**flags, **(p.get_default(FLAGS) or {})}})


def describe(exc: HdtError, args: argparse.Namespace | None) -> str:
    """The one-line error: a parameter's field shown as the command's flag."""
    flags = getattr(args, FLAGS, None) or {}
    if isinstance(exc, InputError) and exc.file is None and exc.field in flags:
        return f"{flags[exc.field]}: {exc.problem}"
    return str(exc)
