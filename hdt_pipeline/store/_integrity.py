"""Checksums of a store's files: recorded when a group is written, verified when it is read.

Each group (the root, ``analysis``, ``synthesis/NAME``) records in its
``checksums`` attribute the CRC-32C of every file its arrays own, keyed by
path relative to the group. Writers compute them with :func:`checksums`;
readers open a group's arrays through a :class:`VerifyingStore`, which checks
a file against its recorded CRC-32C the first time any byte of it is read, so
no stage computes on a damaged file: it stops with a :class:`StoreError`
naming the file. ``hdt check`` (:mod:`.check`) verifies every file at once.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncGenerator, Iterable, Mapping
from pathlib import Path

import google_crc32c
from zarr.abc.store import ByteRequest
from zarr.core.buffer import Buffer, BufferPrototype
from zarr.storage import LocalStore, WrapperStore

from ..errors import StoreError
from ..hashing import file_checksum

#: File names zarr reads as metadata (v3, and the v2 names it probes for); not checksummed.
_METADATA = frozenset({"zarr.json", ".zarray", ".zgroup", ".zattrs", ".zmetadata"})


def is_group(meta: Path) -> bool:
    """True when the ``zarr.json`` at ``meta`` describes a group."""
    try:
        return json.loads(meta.read_text()).get("node_type") == "group"
    except (OSError, ValueError):
        return False


def group_files(group_dir: Path) -> list[Path]:
    """Files a group owns: its arrays' files, not its own zarr.json nor sub-groups."""
    out = []
    for child in sorted(group_dir.iterdir()):
        if child.name.startswith("."):
            continue
        meta = child / "zarr.json"
        if child.is_dir() and meta.exists():
            if is_group(meta):
                continue
            out.extend(sorted(p for p in child.rglob("*") if p.is_file()))
    return out


def checksums(group_dir: Path, known: Mapping[str, str] | None = None) -> dict[str, str]:
    """CRC-32C of every file the group owns; ``known`` ones (by relative path) are not re-read."""
    known = known or {}
    rels = [str(p.relative_to(group_dir)) for p in group_files(group_dir)]
    return {r: known.get(r) or file_checksum(group_dir / r) for r in rels}


def recorded_checksums(group_dir: Path) -> dict[str, str] | None:
    """The ``checksums`` attribute of the group at ``group_dir`` (None: it records none)."""
    return json.loads((group_dir / "zarr.json").read_text()).get("attributes", {}).get("checksums")


class VerifyingStore(WrapperStore[LocalStore]):
    """A read-only zarr store over a group's folder that verifies each file on first read.

    A file listed in ``expected`` (relative path -> ``"crc32c:<8 hex>"``) is
    checked the first time any part of it is asked for: a whole-file read is
    checked on the bytes read (no second read); a partial read (one inner
    chunk of a shard) checks the whole file first, streaming it in bounded
    pieces, then reads its part. Files found intact are remembered for the
    life of this object. Metadata files pass unchecked; a data file that is
    not listed, or listed but missing, is refused like a damaged one.

    Raises
    ------
    StoreError : from a read, naming the damaged, missing or unlisted file.
    """

    def __init__(
        self,
        store: LocalStore,
        expected: Mapping[str, str],
        verified: set[str] | None = None,
    ) -> None:
        super().__init__(store)
        self._expected = {Path(k).as_posix(): v for k, v in expected.items()}
        self._verified = set() if verified is None else verified

    @classmethod
    def of_group(cls, group_dir: Path) -> VerifyingStore:
        """The group at ``group_dir``, its files checked against its recorded checksums."""
        return cls(LocalStore(group_dir, read_only=True), recorded_checksums(group_dir) or {})

    def _with_store(self, store: LocalStore) -> VerifyingStore:
        return type(self)(store, self._expected, self._verified)

    def path(self, key: str) -> Path:
        """The file of ``key``."""
        return Path(self._store.root) / key

    def _refuse(self, key: str, problem: str) -> StoreError:
        return StoreError(str(self.path(key)), problem)

    def _compare(self, key: str, actual: str) -> None:
        recorded = self._expected[key]
        if actual != recorded:
            raise self._refuse(
                key,
                f"checksum mismatch (recorded {recorded}, read {actual}): the file is damaged; "
                "`hdt check` lists every damaged file",
            )
        self._verified.add(key)

    def _needs_check(self, key: str) -> bool:
        return key not in self._verified and key.rsplit("/", 1)[-1] not in _METADATA

    def verify(self, key: str) -> bool:
        """Check file ``key`` against its recorded CRC-32C unless done before (streaming it).

        Returns
        -------
        True when the file is there and intact; False when it is absent and not
        listed (an empty chunk or shard: zarr reads its fill value).

        Raises
        ------
        StoreError : the file is damaged, listed but missing, or there but not listed.
        """
        if not self._needs_check(key):
            return True
        if key not in self._expected:
            if self.path(key).exists():
                raise self._refuse(key, "file not in the group's checksums; cannot be trusted")
            return False
        try:
            actual = file_checksum(self.path(key))
        except FileNotFoundError:
            raise self._refuse(key, "file missing (listed in the group's checksums)") from None
        self._compare(key, actual)
        return True

    async def get(
        self, key: str, prototype: BufferPrototype, byte_range: ByteRequest | None = None
    ) -> Buffer | None:
        if not self._needs_check(key):
            return await self._store.get(key, prototype, byte_range)
        if byte_range is None and key in self._expected:
            whole = await self._store.get(key, prototype)
            if whole is None:
                raise self._refuse(key, "file missing (listed in the group's checksums)")
            self._compare(key, f"crc32c:{google_crc32c.value(whole.as_numpy_array()):08x}")
            return whole
        if not await asyncio.to_thread(self.verify, key):
            return None  # an absent chunk: zarr reads its fill value
        return await self._store.get(key, prototype, byte_range)

    async def get_partial_values(
        self,
        prototype: BufferPrototype,
        key_ranges: Iterable[tuple[str, ByteRequest | None]],
    ) -> list[Buffer | None]:
        return [await self.get(key, prototype, byte_range) for key, byte_range in key_ranges]

    async def _get_many(
        self, requests: Iterable[tuple[str, BufferPrototype, ByteRequest | None]]
    ) -> AsyncGenerator[tuple[str, Buffer | None], None]:
        for key, prototype, byte_range in requests:
            yield key, await self.get(key, prototype, byte_range)
