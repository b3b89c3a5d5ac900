"""The registry convention shared by every method family."""

from __future__ import annotations

import pytest

from hdt_pipeline.errors import ParameterError
from hdt_pipeline.registry import MethodSpec, Registry


def test_names_capabilities_and_unknown_name():
    reg = Registry(
        "widget",
        MethodSpec("a", len, "the first", frozenset({"fast"})),
        MethodSpec("b", str, "the second"),
    )
    assert reg.names == ("a", "b") and list(reg) == ["a", "b"] and len(reg) == 2
    assert reg.with_capability("fast") == ("a",)
    assert reg.spec("b").run is str
    with pytest.raises(ParameterError, match="unknown widget 'c'; expected one of a, b"):
        reg.spec("c", "kind")


def test_a_name_is_registered_once():
    with pytest.raises(ValueError, match="twice"):
        Registry("widget", MethodSpec("a", len, ""), MethodSpec("a", str, ""))
