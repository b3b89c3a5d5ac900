"""The one registry convention of every method family (synthesis, analysis, render interpolation).

A family is a :class:`Registry`: a read-only mapping from a method's name to its
:class:`MethodSpec`, which holds the import path of the function that runs it
(``"hdt_pipeline.synthesis.quilt:quilt"``), a one-line summary (the CLI's help)
and the capabilities callers branch on. Each name is written once, in the
registry module of its family (``synthesis/registry.py``, ``analysis/registry.py``,
``lookup/registry.py``), which imports no implementation: parameter dataclasses
take their choices from it (``choices=REGISTRY``) and ``hdt CMD --help`` lists
the methods without loading them. Stages dispatch through :meth:`Registry.spec`,
which raises the parameter's own error for an unknown name, and call
:attr:`MethodSpec.run`, which imports the function the first time it is used.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from .errors import ParameterError


@dataclasses.dataclass(frozen=True)
class MethodSpec:
    """One method of a family.

    Attributes
    ----------
    name : the name users give (``--method quilt``)
    target : where the function is, ``"package.module:name"`` (``name`` may be dotted:
        ``"module:Class.build"``); imported by :attr:`run` on first use
    summary : one line for ``--help``
    capabilities : names of what the method can do or needs (``"patches"``, ``"texels"``, ...)
    """

    name: str
    target: str
    summary: str
    capabilities: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        module, _, attr = self.target.partition(":")
        if not module or not attr:
            raise ValueError(f"method {self.name!r}: target {self.target!r} is not 'module:name'")

    @functools.cached_property
    def run(self) -> Callable[..., Any]:
        """The function (its signature is the family's, documented by the registry's owner).

        Imported from :attr:`target` the first time it is read.
        """
        module, _, attr = self.target.partition(":")
        value: Any = importlib.import_module(module)
        for part in attr.split("."):
            value = getattr(value, part)
        return value

    def can(self, capability: str) -> bool:
        """True when the method has ``capability``."""
        return capability in self.capabilities


class Registry(Mapping[str, MethodSpec]):
    """The methods of one family, in the order they were registered."""

    def __init__(self, family: str, *specs: MethodSpec) -> None:
        self.family = family
        self._specs: dict[str, MethodSpec] = {}
        for s in specs:
            if s.name in self._specs:
                raise ValueError(f"{family}: method {s.name!r} registered twice")
            self._specs[s.name] = s

    def __getitem__(self, name: str) -> MethodSpec:
        return self._specs[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._specs)

    def __len__(self) -> int:
        return len(self._specs)

    @property
    def names(self) -> tuple[str, ...]:
        """Every method's name, in registration order."""
        return tuple(self._specs)

    def with_capability(self, capability: str) -> tuple[str, ...]:
        """Names of the methods that have ``capability``."""
        return tuple(n for n, s in self._specs.items() if s.can(capability))

    def spec(self, name: str, field: str = "method") -> MethodSpec:
        """The spec of ``name``; an unknown name is a :class:`ParameterError` on ``field``."""
        if name not in self._specs:
            raise ParameterError(
                field,
                f"unknown {self.family} {name!r}; expected one of {', '.join(self._specs)}",
                value=name,
            )
        return self._specs[name]
