"""``hdt check``: a store's structure, schema and every checksum, all findings at once."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import zarr

from .. import atomic
from ..hashing import file_checksum
from ..schemas import schema_findings
from ._integrity import group_files, is_group, recorded_checksums


@dataclasses.dataclass(frozen=True)
class Finding:
    """One problem :func:`check_store` found: ``level`` is "error" or "warning"."""

    level: str
    where: str
    message: str


def check_store(path: str | Path) -> list[Finding]:
    """Verify a store's structure, schema and every checksum; collect all findings."""
    path = Path(path)
    findings: list[Finding] = []
    if not (path / "zarr.json").is_file():
        stale = atomic.stale_siblings(path)
        msg = "no store here"
        if stale:
            msg += f" ({len(stale)} unfinished temporary write(s) beside it, from a killed run)"
        return [Finding("error", str(path), msg)]
    for stale in atomic.stale_siblings(path):
        findings.append(Finding("warning", str(stale), "unfinished temporary write (ignored)"))
    try:
        root = zarr.open_group(store=str(path), mode="r")
        attrs = dict(root.attrs)
    except (ValueError, OSError) as exc:
        return [Finding("error", str(path), f"unreadable root group: {exc}")]
    for f in schema_findings(attrs, "store"):
        findings.append(Finding("error", str(path / "zarr.json"), f))
    groups = [path] + [
        p.parent for p in sorted(path.rglob("zarr.json")) if p.parent != path and is_group(p)
    ]
    for gdir in groups:
        if any(part.startswith(".") for part in gdir.relative_to(path).parts):
            continue
        expected = recorded_checksums(gdir)
        if expected is None:
            if gdir != path and group_files(gdir):
                findings.append(Finding("error", str(gdir), "group has no checksums"))
            continue
        actual = {str(p.relative_to(gdir)) for p in group_files(gdir)}
        for rel in sorted(set(expected) - actual):
            findings.append(Finding("error", str(gdir / rel), "file missing"))
        for rel in sorted(actual - set(expected)):
            findings.append(Finding("error", str(gdir / rel), "file not in checksums"))
        for rel in sorted(set(expected) & actual):
            if file_checksum(gdir / rel) != expected[rel]:
                findings.append(Finding("error", str(gdir / rel), "checksum mismatch"))
    return findings
