"""Lazy package exports: a package's public names imported from their submodules on first use.

A stage package (``hdt_pipeline.analysis``, ...) re-exports its entry points, but
importing the package must not import them: ``hdt analyze --help`` imports
``hdt_pipeline.analysis.params``, which runs the package's ``__init__`` first. The
``__init__`` therefore declares a table instead of importing::

    _EXPORTS = {"analyze": "analyze", "AnalysisParams": "params"}  # name -> submodule
    __all__ = sorted(_EXPORTS)
    lazy.exports(__name__, _EXPORTS)

and ``from hdt_pipeline.analysis import analyze`` imports ``.analyze`` then (PEP 562
module ``__getattr__``; ``dir()`` lists the table's names too).

A name may equal its submodule's: then it is the submodule's attribute of that name
(the function ``analyze`` of ``analysis/analyze.py``), or the submodule itself if it
has none (``store.groups``). Importing such a submodule directly binds the *module*
on the package (the import system sets the attribute once the submodule has
loaded), which would hide the function; the package's class keeps the function in
its place, as an eager ``from .analyze import analyze`` did.
"""

from __future__ import annotations

import importlib
import sys
import types
from collections.abc import Mapping
from typing import Any


class _LazyPackage(types.ModuleType):
    """A package whose exported names, bound to their same-named submodule, stay the names."""

    _hdt_exports: Mapping[str, str]

    def __setattr__(self, name: str, value: Any) -> None:
        exports = self.__dict__.get("_hdt_exports", {})
        if isinstance(value, types.ModuleType) and exports.get(name) == name:
            value = _export(value, name)
        super().__setattr__(name, value)


def _export(submodule: types.ModuleType, name: str) -> Any:
    """The exported ``name`` of ``submodule``: its attribute, or the submodule if it has none."""
    return getattr(submodule, name) if name in submodule.__dict__ else submodule


def exports(package: str, table: Mapping[str, str]) -> None:
    """Make ``package`` import each name of ``table`` (name -> submodule) on first access.

    Call it from the package's ``__init__`` with ``__name__``.
    """
    module = sys.modules[package]
    table = dict(table)

    def __getattr__(name: str) -> Any:
        if name not in table:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        submodule = importlib.import_module(f"{package}.{table[name]}")
        value = _export(submodule, name) if table[name] == name else getattr(submodule, name)
        setattr(module, name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(module.__dict__) | set(table))

    module.__getattr__ = __getattr__
    module.__dir__ = __dir__
    module._hdt_exports = table
    module.__class__ = _LazyPackage
