"""Tiles as source maps: the BTF of a synthesized tile is a lazy gather.

A synthesis result is a *source map* ``[Ho, Wo, 2]`` int32 of ``(row, col)``
positions into the exemplar, stored as ``synthesis/NAME/source_map``. The tile
under condition ``c`` is ``texels[c][map[..., 0], map[..., 1]]``: computed only
for the conditions a caller asks for, and identical in structure across all
conditions. ``--synthesis none`` is the identity map (the exemplar as the tile).

A texel's *vector* (:func:`texel_vectors`) is its value under every condition
and channel, what analysis features and synthesis metrics compare.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .store import Store, groups, read_conditions, read_group


def identity_map(height: int, width: int) -> np.ndarray:
    """Source map of the exemplar itself: (height, width, 2) int32."""
    rows, cols = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    return np.stack([rows, cols], axis=-1).astype(np.int32)


def source_map(store: Store, name: str | None) -> np.ndarray:
    """The source map of synthesis ``name`` (or the identity for None / "none").

    Returns
    -------
    (Ho, Wo, 2) int32 of (row, col) into the exemplar.
    """
    if name in (None, "none"):
        return identity_map(store.shape[0], store.shape[1])
    if not isinstance(store, Store):
        raise InputError(
            str(store.path), "a .btf file holds no synthesis; use --synthesis none", field=name
        )
    arrays, _ = read_group(store.path, groups.synthesis(name))
    if groups.SOURCE_MAP not in arrays:
        raise InputError(str(store.path), f"synthesis {name!r} has no source_map", field=name)
    return arrays[groups.SOURCE_MAP].astype(np.int32)


def gather(texels: np.ndarray, smap: np.ndarray) -> np.ndarray:
    """Apply a source map: texels (k, H, W, C) or (H, W, C) -> (k, Ho, Wo, C) or (Ho, Wo, C)."""
    return texels[..., smap[..., 0], smap[..., 1], :]


def tile_conditions(
    store: Store, name: str | None, index: np.ndarray | list[int] | int
) -> np.ndarray:
    """The synthesized tile under some conditions (only those are read).

    Returns
    -------
    (k, Ho, Wo, C) float32, or (Ho, Wo, C) for a scalar index.
    """
    return gather(read_conditions(store, index), source_map(store, name))


def texel_vectors(texels: np.ndarray) -> np.ndarray:
    """(k, H, W, C) float32 texels under k conditions -> (H*W, k*C) float32 vectors."""
    k, h, w, c = texels.shape
    return np.ascontiguousarray(
        np.transpose(texels, (1, 2, 0, 3)).reshape(h * w, k * c), dtype=np.float32
    )
