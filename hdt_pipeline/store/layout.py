"""The store's format: its name, the root arrays, the chunking and the on-disk dtypes."""

from __future__ import annotations

FORMAT = "hdt.store/1"
#: The root arrays: the texels and the conditions they were captured under.
TEXELS = "texels"
CONDITIONS = "conditions"
#: Conditions per shard file of ``texels``.
SHARD_CONDITIONS = 128
#: Conditions per inner chunk of a shard.
INNER_CONDITIONS = 16
#: Largest inner-chunk extent along an image axis, in texels.
INNER_TILE = 64
DTYPES = ("float16", "float32")


def inner_tile(n: int) -> int:
    """Inner-chunk extent along an image axis of ``n`` texels: ``ceil(n / k)`` for
    ``k = ceil(n / INNER_TILE)`` equal tiles, so the shard (a whole number of
    tiles) pads fewer than ``k`` texels (72 -> 2 x 36, 127 -> 2 x 64)."""
    k = -(-n // INNER_TILE)
    return -(-n // k)


def shard_key(shard: int) -> str:
    """The zarr key of ``texels``' shard file number ``shard`` (relative to the store)."""
    return f"{TEXELS}/c/{shard}/0/0/0"
