"""Helpers for frozen parameter dataclasses validated in ``__post_init__``."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from .errors import ParameterError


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


def check_choice(name: str, value: Any, choices: tuple | list | dict) -> None:
    """Raise :class:`ParameterError` unless ``value`` is one of ``choices``."""
    if value not in choices:
        allowed = ", ".join(str(c) for c in choices)
        raise ParameterError(name, f"expected one of {allowed}, got {value!r}", value=value)


def as_dict(params: Any) -> dict:
    """Plain JSON-ready dict of a parameter dataclass (for provenance and hashes)."""
    return dataclasses.asdict(params)
