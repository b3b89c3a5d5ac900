"""``package_asset``: an asset and the files it references as one .usdz file.

The package holds the asset layer (first, as the usdz format requires) and
every *file* the layer depends on (the baked texture), each under its path
relative to the asset's folder, so the layer's relative asset paths resolve
inside the package unchanged. ``UsdUtils.CreateNewUsdzPackage`` cannot be
used as is: it tries to add every dependency, and the store (``hdt:store``)
is a directory of measured data, not a file a package can hold. The store
path stays as written, relative to the folder holding the asset (the .usda
or the .usdz), so a .usdz placed beside the .usda names the same store.

An override layer (``hdt map`` on a USD asset) depends on the user's asset
outside its folder: then the layer and everything it depends on are first
localized by ``UsdUtils.LocalizeAsset`` (which copies them into one folder and
rewrites the paths between them), the store left out and its path restored.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .. import atomic
from ..asset import contract as C
from ..asset.reader import usd_error
from ..errors import MeshError, ParameterError


def package_asset(asset_path: str | Path, out_path: str | Path) -> dict:
    """Write ``out_path`` (.usdz) from ``asset_path`` atomically.

    Returns
    -------
    dict : ``asset``, ``usdz``, ``files`` (the package's contents, layer first),
        ``skipped`` (directories such as the store, left outside), ``bytes``

    Raises
    ------
    MeshError : the asset is missing or unreadable, or references a file outside its folder.
    """
    from pxr import Sdf, UsdUtils

    asset_path, out_path = Path(asset_path), Path(out_path)
    if out_path.suffix.lower() != ".usdz":
        raise ParameterError("--out", f"expected a .usdz path, got {out_path}")
    if not asset_path.is_file():
        raise MeshError(str(asset_path), "asset not found")
    try:
        layers, assets, _unresolved = UsdUtils.ComputeAllDependencies(
            Sdf.AssetPath(str(asset_path))
        )
    except Exception as exc:  # Tf.ErrorException
        raise MeshError(str(asset_path), f"cannot open USD asset: {usd_error(exc)}") from None
    if not layers:
        raise MeshError(str(asset_path), "cannot open USD asset")
    root = asset_path.resolve().parent
    deps = [Path(d).resolve() for d in [layer.realPath for layer in layers[1:]] + list(assets)]
    outside = any(
        p.is_file() and os.path.relpath(p, root).replace(os.sep, "/").startswith("../")
        for p in deps
    )
    with tempfile.TemporaryDirectory() as scratch:
        layer_path = asset_path
        if outside:
            layer_path, deps = _localized(asset_path, Path(scratch))
            root = layer_path.parent
        return {"asset": str(asset_path), **_write_package(layer_path, out_path, root, deps)}


def _localized(asset_path: Path, folder: Path) -> tuple[Path, list[Path]]:
    """The asset and its dependencies copied into ``folder`` with their paths rewritten;
    the ``hdt:store`` directories left out and their paths put back as authored."""
    from pxr import Sdf, UsdUtils

    stores: dict[str, str] = {}

    def keep_store_out(layer, info):
        if Path(layer.ComputeAbsolutePath(info.assetPath)).is_dir():
            stores[layer.identifier] = info.assetPath
            return UsdUtils.DependencyInfo()
        return info

    UsdUtils.LocalizeAsset(Sdf.AssetPath(str(asset_path)), str(folder), False, keep_store_out)
    local = folder / asset_path.name
    layer = Sdf.Layer.FindOrOpen(str(local))
    authored = stores.get(Sdf.Layer.FindOrOpen(str(asset_path)).identifier)

    def restore(path):
        spec = layer.GetAttributeAtPath(path) if path.IsPropertyPath() else None
        if authored and spec and spec.name == C.STORE:
            spec.default = Sdf.AssetPath(authored)

    layer.Traverse(Sdf.Path.absoluteRootPath, restore)
    layer.Save()
    deps = sorted(p for p in folder.rglob("*") if p.is_file() and p != local)
    return local, deps


def _write_package(asset_path: Path, out_path: Path, root: Path, deps: list[Path]) -> dict:
    from pxr import Sdf

    members: list[tuple[Path, str]] = [(asset_path.resolve(), asset_path.name)]
    skipped: list[str] = []
    for p in deps:
        if not p.is_file():
            skipped.append(str(p))
            continue
        rel = os.path.relpath(p, root).replace(os.sep, "/")
        if rel.startswith("../"):
            raise MeshError(str(asset_path), f"references a file outside its folder: {p}")
        if rel not in (m[1] for m in members):
            members.append((p, rel))
    with atomic.writing(out_path) as tmp:
        writer = Sdf.ZipFileWriter.CreateNew(str(tmp))
        for src, name in members:
            writer.AddFile(str(src), name)
        writer.Save()
    return {
        "usdz": str(out_path),
        "files": [name for _, name in members],
        "skipped": skipped,
        "bytes": out_path.stat().st_size,
    }
