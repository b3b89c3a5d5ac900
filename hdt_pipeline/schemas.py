"""Versioned JSON schemas (``schemas/*.schema.json``) and validation against them."""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import SchemaError


def schema_dir() -> Path:
    """The folder holding the schemas: packaged copy in a wheel, ``schemas/`` in a checkout."""
    packaged = Path(str(resources.files("hdt_pipeline"))) / "_schemas"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parent.parent / "schemas"


@cache
def load_schema(name: str) -> dict:
    """The schema ``schemas/NAME.schema.json`` as a dict."""
    return json.loads((schema_dir() / f"{name}.schema.json").read_text())


def schema_findings(doc: Any, name: str, sep: str = "/") -> list[str]:
    """Every violation of schema ``name`` in ``doc``, as ``field: message`` strings.

    ``field`` is the path to the value, its keys joined by ``sep`` (``images/3/file``
    for JSON documents; the pipeline passes ``"."``: a TOML key ``materials.towel.seed``).
    """
    import jsonschema  # here: importing it costs a cached `hdt run` a third of its time

    validator = jsonschema.Draft202012Validator(load_schema(name))
    out = []
    for err in sorted(validator.iter_errors(doc), key=lambda e: list(map(str, e.absolute_path))):
        field = sep.join(str(p) for p in err.absolute_path) or "(root)"
        out.append(f"{field}: {err.message}")
    return out


def validate(doc: Any, name: str, file: str | Path | None, sep: str = "/") -> None:
    """Raise :class:`SchemaError` naming ``file`` and the first failing field.

    The field's keys are joined by ``sep`` (see :func:`schema_findings`).
    """
    findings = schema_findings(doc, name, sep)
    if findings:
        field, _, message = findings[0].partition(": ")
        more = f" (and {len(findings) - 1} more)" if len(findings) > 1 else ""
        raise SchemaError(
            None if file is None else str(file),
            f"does not match schema {name}: {message}{more}",
            field=field,
        )
