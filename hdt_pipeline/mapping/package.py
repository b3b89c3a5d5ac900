"""``package_asset``: an asset and the files it references as one .usdz file.

The package holds the asset layer (first, as the usdz format requires) and
every *file* the layer depends on (the baked texture), each under its path
relative to the asset's folder, so the layer's relative asset paths resolve
inside the package unchanged. ``UsdUtils.CreateNewUsdzPackage`` cannot be
used as is: it tries to add every dependency, and the store (``hdt:store``)
is a directory of measured data, not a file a package can hold. The store
path stays as written, relative to the folder holding the asset (the .usda
or the .usdz), so a .usdz placed beside the .usda names the same store.
"""

from __future__ import annotations

import os
from pathlib import Path

from .. import atomic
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
    members: list[tuple[Path, str]] = [(asset_path.resolve(), asset_path.name)]
    skipped: list[str] = []
    for dep in [layer.realPath for layer in layers[1:]] + list(assets):
        p = Path(dep).resolve()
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
        "asset": str(asset_path),
        "usdz": str(out_path),
        "files": [name for _, name in members],
        "skipped": skipped,
        "bytes": out_path.stat().st_size,
    }
