"""Content hashes used for checksums, provenance and stage caching."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import google_crc32c

#: Read size of :func:`file_checksum`: small enough to stay in cache, 3-4x faster than 8 MB.
_CHUNK = 256 << 10


def canonical_json(obj: Any) -> bytes:
    """Deterministic JSON bytes (sorted keys, no whitespace, numpy scalars as Python)."""

    def default(o: Any) -> Any:
        # numpy is not imported here: a numpy value exists only once numpy is loaded
        # (a cached ``hdt run`` stamps its plan without it)
        numpy = sys.modules.get("numpy")
        if numpy is not None and isinstance(o, numpy.generic | numpy.ndarray):
            return o.item() if isinstance(o, numpy.generic) else o.tolist()
        if isinstance(o, Path):
            return str(o)
        raise TypeError(f"not JSON serialisable: {type(o).__name__}")

    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=default).encode()


def hash_json(obj: Any) -> str:
    """sha256 hex digest of :func:`canonical_json` of ``obj``."""
    return hashlib.sha256(canonical_json(obj)).hexdigest()


def hash_file(path: str | Path) -> str:
    """sha256 hex digest of a file's bytes."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def file_checksum(path: str | Path) -> str:
    """Fast integrity checksum of a file: ``"crc32c:<8 hex digits>"``.

    CRC-32C (hardware-accelerated, several GB/s) detects corruption and change
    of the large data files (store shards, capture images) at a fraction of
    sha256's cost; sha256 (:func:`hash_file`) stays for small documents.
    """
    buf = memoryview(bytearray(_CHUNK))  # reused, so it stays in the CPU's cache
    crc = 0
    with open(path, "rb", buffering=0) as f:
        while n := f.readinto(buf):
            crc = google_crc32c.extend(crc, buf[:n])
    return f"crc32c:{crc:08x}"
