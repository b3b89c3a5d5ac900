"""Temporary siblings that keep the target's extension (USD and OIIO pick formats by it)."""

from __future__ import annotations

import uuid
from pathlib import Path


def temp_path(target: Path) -> Path:
    """A fresh hidden path beside ``target`` with the same suffix, e.g. ``.a.tmp-1f2e.usda``."""
    target = Path(target)
    return target.parent / f".{target.stem}.tmp-{uuid.uuid4().hex[:8]}{target.suffix}"
