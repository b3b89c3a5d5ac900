"""Which meshes of a USD asset ``hdt map`` maps: path patterns, an existing material, or all.

A target is a UsdGeomMesh prim of the composed stage and the prims our
material is bound to on it: the mesh itself, or, when it was chosen through
``--material`` and that material is bound to some of its GeomSubsets, those
subsets (the faces the user's material covered, e.g. the seat fabric of a car).

Meshes inside instances (instance proxies) cannot take overrides: USD
refuses opinions authored on an instance proxy, so a targeted one is a clear
error that names the instanceable prim to make non-instanceable.
"""

from __future__ import annotations

import dataclasses
import fnmatch

from ..errors import MeshError


@dataclasses.dataclass(frozen=True)
class Target:
    """A mesh to map.

    ``path`` : the mesh prim; ``bind`` : the prims our material is bound to
    (the mesh, or GeomSubsets of it).
    """

    path: str
    bind: tuple[str, ...]


def split_list(text: str | None) -> tuple[str, ...]:
    """``"a, b"`` -> ``("a", "b")``; None or empty -> ``()``."""
    return tuple(p.strip() for p in (text or "").split(",") if p.strip())


def _instance_root(prim):
    while prim and not prim.IsInstance():
        prim = prim.GetParent()
    return prim


def _meshes(stage):
    from pxr import Usd, UsdGeom

    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdGeom.Mesh):
            yield prim


def _refuse_instance(file: str, prim) -> None:
    if prim.IsInstanceProxy():
        root = _instance_root(prim)
        raise MeshError(
            file,
            f"is inside the instance {root.GetPath()} (instanceable): an override layer cannot "
            "author on instance proxies; make that prim non-instanceable or target other meshes",
            field=str(prim.GetPath()),
        )


def select_targets(file: str, stage, patterns: tuple[str, ...], material: str | None) -> list:
    """The meshes to map, in stage traversal order.

    Parameters
    ----------
    Meshes without points are left out.

    patterns : fnmatch patterns on prim paths (``/World/seat*``); a mesh matches when its
        path or one of its ancestors' matches (so a pattern may name a group)
    material : path of a material of the asset: the meshes (or GeomSubsets) bound to it

    Raises
    ------
    MeshError : nothing matched, the material is not a material, or a target is instanced.
    """
    from pxr import UsdGeom, UsdShade

    targets: list[Target] = []
    if material is not None:
        mat_prim = stage.GetPrimAtPath(material) if material.startswith("/") else None
        if not mat_prim or not mat_prim.IsA(UsdShade.Material):
            raise MeshError(file, "is not a material of the asset", field=material)
    for prim in _meshes(stage):
        path = str(prim.GetPath())
        if not UsdGeom.Mesh(prim).GetPointsAttr().HasValue():
            continue
        if patterns and not any(
            fnmatch.fnmatchcase(p, pat) for pat in patterns for p in _self_and_ancestors(path)
        ):
            continue
        bind = (path,)
        if material is not None:
            bind = tuple(_bound_to(prim, material))
            if not bind:
                continue
        _refuse_instance(file, prim)
        targets.append(Target(path, bind))
    if not targets:
        what = f"bound to {material}" if material else "matching " + ", ".join(patterns or ("*",))
        raise MeshError(file, f"no mesh {what}", field="--material" if material else "--prims")
    return targets


def _self_and_ancestors(path: str):
    while path and path != "/":
        yield path
        path = path.rsplit("/", 1)[0]


def _bound_to(prim, material: str):
    """The mesh's path when its own binding resolves to ``material``, else its subsets that do."""
    from pxr import UsdShade

    api = UsdShade.MaterialBindingAPI(prim)
    subsets = [
        s.GetPrim()
        for s in api.GetMaterialBindSubsets()
        if str(UsdShade.MaterialBindingAPI(s.GetPrim()).ComputeBoundMaterial()[0].GetPath())
        == material
    ]
    if subsets:
        return [str(s.GetPath()) for s in subsets]
    bound = api.ComputeBoundMaterial()[0]
    return [str(prim.GetPath())] if bound and str(bound.GetPath()) == material else []
