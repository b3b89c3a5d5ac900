"""Parsers for option values shared by several commands (vectors, sizes, conditions)."""

from __future__ import annotations

import math

from ..errors import InputError


def floats(option: str, text: str, count: int) -> tuple[float, ...]:
    """``"1,2,3"`` -> (1.0, 2.0, 3.0); exactly ``count`` finite numbers or InputError."""
    try:
        vals = tuple(float(t) for t in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != count or not all(math.isfinite(v) for v in vals):
        raise InputError(option, f"expected {count} comma-separated numbers, got {text!r}")
    return vals


def size(option: str, text: str) -> tuple[int, int]:
    """``"512"`` or ``"640x480"`` (width x height) -> (width, height), both >= 1."""
    parts = text.lower().split("x")
    try:
        vals = [int(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2 or min(vals) < 1:
        raise InputError(option, f"expected N or WxH with positive integers, got {text!r}")
    return vals[0], vals[1]


def condition(option: str, text: str) -> int | tuple[float, float, float, float]:
    """``"INDEX"`` -> int, or ``"tv,pv,tl,pl"`` (degrees) -> 4 floats in degrees.

    The index's range is the store's, checked by :func:`hdt_pipeline.export.export`.
    """
    if "," not in text:
        try:
            return int(text)
        except ValueError:
            raise InputError(
                option, f"expected an index or theta_v,phi_v,theta_l,phi_l, got {text!r}"
            ) from None
    return floats(option, text, 4)  # type: ignore[return-value]
