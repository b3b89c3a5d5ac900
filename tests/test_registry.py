"""The registry convention shared by every method family."""

from __future__ import annotations

import os.path

import pytest

from hdt_pipeline.analysis.registry import ANALYSIS_METHODS
from hdt_pipeline.errors import ParameterError
from hdt_pipeline.lookup.registry import INTERPOLATIONS
from hdt_pipeline.registry import MethodSpec, Registry
from hdt_pipeline.synthesis.registry import SYNTHESIS_METHODS


def test_names_capabilities_and_unknown_name():
    reg = Registry(
        "widget",
        MethodSpec("a", "builtins:len", "the first", frozenset({"fast"})),
        MethodSpec("b", "builtins:str", "the second"),
    )
    assert reg.names == ("a", "b") and list(reg) == ["a", "b"] and len(reg) == 2
    assert reg.with_capability("fast") == ("a",)
    assert reg.spec("b").run is str
    with pytest.raises(ParameterError, match="unknown widget 'c'; expected one of a, b"):
        reg.spec("c", "kind")


def test_a_name_is_registered_once():
    with pytest.raises(ValueError, match="twice"):
        Registry("widget", MethodSpec("a", "builtins:len", ""), MethodSpec("a", "builtins:str", ""))


def test_the_function_is_imported_on_first_use():
    spec = MethodSpec("a", "no_such_module_of_hdt:run", "")  # registering imports nothing
    with pytest.raises(ModuleNotFoundError, match="no_such_module_of_hdt"):
        spec.run  # noqa: B018
    dotted = MethodSpec("join", "os:path.join", "")
    assert dotted.run is os.path.join and dotted.run is dotted.run


def test_a_target_names_a_module_and_a_function():
    for bad in ("builtins.len", ":len", "builtins:"):
        with pytest.raises(ValueError, match="not 'module:name'"):
            MethodSpec("a", bad, "")


@pytest.mark.parametrize("registry", [SYNTHESIS_METHODS, ANALYSIS_METHODS, INTERPOLATIONS])
def test_every_registered_method_resolves_to_its_function(registry):
    for name, spec in registry.items():
        module, _, attr = spec.target.partition(":")
        assert callable(spec.run), name
        assert spec.run.__module__ == module and spec.run.__qualname__ == attr, name
