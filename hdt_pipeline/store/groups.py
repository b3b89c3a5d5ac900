"""The groups the stages add to a store: their names, atomic writes and verified reads.

``analysis``            written by ``hdt analyze`` (``schemas/analysis.schema.json``);
                        its arrays include ``features`` (H, W, K), and the picture
                        ``importance.png`` sits beside them
``synthesis/NAME``      written by ``hdt synthesize`` (``schemas/synthesis.schema.json``);
                        ``source_map`` (Ho, Wo, 2) int32

Every stage names a group, or an array in one, through this module.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Collection
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .. import atomic
from ..errors import StoreError

if TYPE_CHECKING:
    import numpy as np

ANALYSIS = "analysis"
#: The parent of every synthesis group.
SYNTHESES = "synthesis"
#: Arrays and files of the groups that more than one stage reads or writes.
FEATURES = "features"
IMPORTANCE_PICTURE = "importance.png"
SOURCE_MAP = "source_map"


def synthesis(name: str) -> str:
    """The group of synthesis ``name``: ``synthesis/NAME``."""
    return f"{SYNTHESES}/{name}"


def _ensure_parent_groups(store_path: Path, name: str) -> None:
    parts = name.split("/")[:-1]
    cur = store_path
    for p in parts:
        cur = cur / p
        meta = cur / "zarr.json"
        if not meta.exists():
            cur.mkdir(parents=True, exist_ok=True)
            atomic.write_bytes(
                meta,
                json.dumps({"zarr_format": 3, "node_type": "group", "attributes": {}}).encode(),
            )


def write_group(
    store_path: str | Path,
    name: str,
    arrays: dict[str, np.ndarray],
    attrs: dict[str, Any],
    chunks: dict[str, tuple[int, ...]] | None = None,
) -> Path:
    """Write (or replace) a group ``name`` (:data:`ANALYSIS`, :func:`synthesis`) atomically.

    The group is built in a hidden temporary inside the store and renamed into
    place; its attributes gain ``checksums`` of its array files.

    Returns
    -------
    Path of the group directory.
    """
    store_path = Path(store_path)
    if not (store_path / "zarr.json").is_file():
        raise StoreError(str(store_path), "not an hdt store (no zarr.json)")
    _ensure_parent_groups(store_path, name)
    target = store_path / name
    tmp = atomic.temp_sibling(target)
    try:
        # here, not at the top: the group names are read without numpy or zarr
        import numpy as np
        import zarr

        from ._integrity import checksums

        g = zarr.open_group(store=str(tmp), mode="w")
        for key, value in arrays.items():
            value = np.ascontiguousarray(value)
            a = g.create_array(
                key,
                shape=value.shape,
                dtype=value.dtype,
                chunks=(chunks or {}).get(key, "auto"),
                compressors=None,
            )
            a[...] = value
        full = dict(attrs)
        full["checksums"] = checksums(tmp)
        g.attrs.update(json.loads(json.dumps(full)))
        atomic.replace(tmp, target)
    finally:
        atomic.remove(tmp)
    return target


def has_group(store_path: str | Path, name: str) -> bool:
    """True when the store holds a complete group ``name``."""
    return (Path(store_path) / name / "zarr.json").is_file()


def read_group(
    store_path: str | Path, name: str, only: Collection[str] | None = None
) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays (read into memory, each file verified against the group's checksums)
    and attributes of group ``name``; with ``only``, just the arrays of those names
    that it holds.

    Raises
    ------
    StoreError : the group does not exist (names the stage that writes it), or one
        of its files is damaged, missing or not in its checksums (names the file).
    """
    store_path = Path(store_path)
    if not has_group(store_path, name):
        raise StoreError(str(store_path), f"store has no {name!r} group", field=name)
    import numpy as np
    import zarr

    from ._integrity import VerifyingStore

    g = zarr.open_group(store=VerifyingStore.of_group(store_path / name), mode="r")
    with warnings.catch_warnings():
        # a group may hold plain files beside its arrays (analysis/importance.png)
        warnings.filterwarnings("ignore", "Object at .* is not recognized", UserWarning)
        arrays = {k: np.asarray(v[...]) for k, v in g.arrays() if only is None or k in only}
    return arrays, dict(g.attrs)


def list_groups(store_path: str | Path, parent: str) -> list[str]:
    """Names of the complete child groups of ``parent`` (e.g. :data:`SYNTHESES`)."""
    base = Path(store_path) / parent
    if not base.is_dir():
        return []
    return sorted(
        p.name for p in base.iterdir() if not p.name.startswith(".") and (p / "zarr.json").is_file()
    )
