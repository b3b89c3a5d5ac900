"""The asset contract: the HdtMaterialAPI tokens are the schema's attributes, and no
module spells an asset name outside :mod:`hdt_pipeline.asset.contract`."""

from __future__ import annotations

import ast
from pathlib import Path

from pxr import Usd

import hdt_pipeline
from hdt_pipeline.asset import contract

PACKAGE = Path(hdt_pipeline.__file__).resolve().parent
ADDON = PACKAGE / "blender" / "hdt_btf" / "__init__.py"


def test_material_tokens_are_the_schema_attributes():
    attrs = contract.schema_attributes()
    assert tuple(attrs) == contract.MATERIAL_ATTRIBUTES
    assert attrs[contract.STORE] == "asset" and attrs[contract.LIGHT_COUNT] == "int"
    # and the schema USD registered from plugInfo.json is that file
    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(contract.API_SCHEMA)
    assert set(definition.GetPropertyNames()) == set(contract.MATERIAL_ATTRIBUTES)


def _literals(tree: ast.AST):
    """String constants of a module that are not docstrings."""
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            if id(node) not in docstrings:
                yield node
        elif isinstance(node, ast.JoinedStr):
            parts = [v.value for v in node.values if isinstance(v, ast.Constant)]
            if parts:
                yield ast.Constant("".join(str(p) for p in parts), lineno=node.lineno)


def test_asset_names_are_spelled_only_in_the_contract():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == PACKAGE / "asset" / "contract.py" or path.parent == ADDON.parent:
            continue  # the add-on runs in Blender alone: its copies are checked below
        tree = ast.parse(path.read_text())
        for node in _literals(tree):
            text = str(node.value)
            if text.startswith(("hdt:", "/Asset")) or "primvars:hdt:" in text:
                found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}: {text!r}")
    assert not found, found


def test_blender_addon_copies_the_contracts_names():
    """The Blender add-on cannot import hdt_pipeline: its copies of the names must agree."""
    copies = {}
    for node in ast.parse(ADDON.read_text()).body:
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
            try:
                copies[node.targets[0].id] = ast.literal_eval(node.value)
            except ValueError:
                continue  # not a literal: not a copied name
    assert copies["API_SCHEMA"] == contract.API_SCHEMA
    assert copies["STORE"] == contract.STORE
    assert copies["WORKING_COLORSPACE"] == contract.WORKING_COLORSPACE
    assert copies["LIGHT_INDEX"] == contract.LIGHT_INDEX
    # the add-on builds MESH_PRIMVARS from these, and names the UV map and attributes by them
    assert copies["ST"] == contract.ST
    assert copies["TANGENTS"] == contract.TANGENTS
    assert copies["TANGENT_SIGNS"] == contract.TANGENT_SIGNS
