"""Captures held in one file: a UBO2003 / ATRIUM zip archive or a UBO2014 ``.btf``.

:func:`scan_container` lists such a file as a :class:`~.manifest.Capture`
(one :class:`~.manifest.Entry` per archive member or per condition, ``member``
naming it), so it goes through the same checks, the same decoding threads and
the same store writer as a folder of images. :class:`Images` is what the
decoding threads read through, for every kind of source: a header and the
pixels of one entry, and the digest that enters the provenance.

Nothing is unpacked to disk: a zip member is read into memory and decoded from
there (:func:`hdt_pipeline.formats.bonn_zip.decode_member`: a JPEG from its bytes,
others from a file in RAM removed after),
a ``.btf`` condition is decoded from the memory-mapped factors
(:class:`~hdt_pipeline.formats.ubo2014_reader.BtfReader`). Memory per entry is
one member's bytes or one decoded condition, so the ingest's bound holds.

Resampling (``--size``) a ``.btf`` whose decode is linear resamples its S*V
planes once instead of every condition (:meth:`Images.resample_factors`; the
ingest does so only when the colour conversion is a matrix, which commutes with
the filter): the same values up to rounding, at a fraction of the cost.

Colour: a zip's ``.jpg`` members are sRGB-encoded, its ``.hdr`` members linear
Rec.709; a ``.btf`` holds the colour space our writer names in its XML, else
linear Rec.709. ``--colorspace`` overrides either.

The format modules are imported where a zip or a ``.btf`` is read: a folder or a
manifest of files needs neither Pillow nor the ``.btf`` layout and its kernels (#16).
"""

from __future__ import annotations

import dataclasses
import hashlib
import threading
import zipfile
from pathlib import Path

import numpy as np

from ..colour_names import LINEAR_REC709
from ..errors import ImageError
from ..hashing import file_checksum
from ..images import ImageInfo, read_image, read_info
from .manifest import OPTION, Capture, Entry
from .resample import resample

#: Where a container's implied colour space is said to come from, in messages.
FROM_FORMAT = "format"


def _entries(path: Path, conditions: np.ndarray, members: list, colorspace: str, where: str):
    deg = np.degrees(conditions)
    return tuple(
        Entry(
            file=path,
            angles_deg=tuple(float(a) for a in deg[i]),
            colorspace=colorspace,
            exposure=1.0,
            where=f"{where}[{i}]",
            colorspace_from=where,
            member=m,
        )
        for i, m in enumerate(members)
    )


def scan_container(path: str | Path, colorspace: str | None = None) -> Capture:
    """A ``.zip`` (UBO2003 / ATRIUM) or ``.btf`` (UBO2014) file as a capture.

    Raises
    ------
    FormatError : the archive or file is malformed (see :func:`.bonn_zip.list_archive`,
        :func:`~hdt_pipeline.formats.ubo2014_layout.parse_header`).
    """
    path = Path(path)
    given = (colorspace, OPTION) if colorspace else None
    if path.suffix.lower() == ".zip":
        from ..formats import bonn_zip

        listing = bonn_zip.list_archive(path)
        cs, cs_from = given or (listing.colorspace, FROM_FORMAT)
        with zipfile.ZipFile(path) as zf:
            crc = {i.filename: i.CRC for i in zf.infolist()}
        listed = "\n".join(f"{m}\0{crc[m]:08x}" for m in listing.members).encode()
        entries = _entries(path, listing.conditions, list(listing.members), cs, cs_from)
        return Capture(
            source=path,
            kind="archive",
            entries=entries,
            grid=None if listing.grid_name == "product" else listing.grid_name,
            digest=hashlib.sha256(listed).hexdigest(),
            ignored=listing.ignored,
        )
    from ..formats.ubo2014_layout import declared_colorspace
    from ..formats.ubo2014_reader import BtfReader

    with BtfReader(path) as btf:
        cs, cs_from = given or (declared_colorspace(btf.header) or LINEAR_REC709, FROM_FORMAT)
        entries = _entries(path, btf.conditions, list(range(btf.header.n_conditions)), cs, cs_from)
        grid = btf.grid_name or None
    return Capture(
        source=path,
        kind="btf",
        entries=entries,
        material=path.stem,
        grid=grid,
        digest=file_checksum(path),
    )


class Images:
    """Headers and pixels of a capture's entries, whatever holds them (thread-safe).

    Use as ``with Images(capture) as images: images.pixels(entry)``.
    """

    def __init__(self, capture: Capture) -> None:
        self.kind = capture.kind
        self._lock = threading.Lock()
        self._zip = zipfile.ZipFile(capture.source) if capture.kind == "archive" else None
        self._btf = None
        if capture.kind == "btf":
            from ..formats.ubo2014_reader import BtfReader

            self._btf = BtfReader(capture.source)

    def resample_factors(self, shape: tuple[int, int], filter_name: str) -> bool:
        """Have a ``.btf``'s conditions come out at ``shape`` by resampling its S*V
        planes once (:meth:`BtfReader.resampled`); False (nothing changed) for other
        sources or a non-linear decode."""
        if self._btf is None or not self._btf.linear:
            return False
        self._btf = self._btf.resampled(*shape, lambda img, to: resample(img, to, filter_name))
        return True

    def header(self, entry: Entry) -> ImageInfo:
        """The entry's image header (no pixels decoded). Raises ImageError / FormatError."""
        if self._btf is not None:
            h = self._btf.header
            return ImageInfo(
                path=str(entry.file),
                width=h.width,
                height=h.height,
                channels=h.n_channels,
                format="ubo2014",
                dtype=str(h.planes[0].dtype),
                colorspace=entry.colorspace,
                channel_names=h.channel_names,
            )
        if self._zip is not None:
            with self._member(entry) as mem:
                info = self._located(entry, read_info, mem)
            return dataclasses.replace(info, path=str(entry.file))
        return read_info(entry.file)

    def pixels(self, entry: Entry, keep_half: bool = False) -> np.ndarray:
        """The entry's pixels, (H, W, C) float32 (or float16 with ``keep_half`` and a half file)."""
        if self._btf is not None:  # serial kernels without the GIL: threads side by side
            return self._btf.read_condition(int(entry.member))
        if self._zip is not None:
            from ..formats.bonn_zip import decode_member

            data = self._member_bytes(entry)
            return self._located(entry, decode_member, data, str(entry.file), entry.member)
        return read_image(entry.file, keep_half)

    def digest(self, entry: Entry, mode: str) -> str:
        """What identifies the entry's bytes in the provenance.

        Files: their CRC-32C ("content") or size and mtime ("stat"); zip members:
        the CRC-32 the archive records (either mode); ``.btf`` conditions: the row,
        the file's CRC-32C being the capture's digest.
        """
        if self._btf is not None:
            return f"row:{entry.member}"
        if self._zip is not None:
            return f"crc32:{self._zip.getinfo(entry.member).CRC:08x}"
        if mode == "content":
            return file_checksum(entry.file)
        st = entry.file.stat()
        return hashlib.sha256(f"{st.st_size}:{st.st_mtime_ns}".encode()).hexdigest()

    def _member_bytes(self, entry: Entry) -> bytes:
        from ..formats.bonn_zip import member_bytes

        with self._lock:  # zipfile reads through one shared file position
            return member_bytes(self._zip, str(entry.file), entry.member)

    def _member(self, entry: Entry):
        from ..formats.bonn_zip import memory_file

        return memory_file(self._member_bytes(entry), Path(entry.member).suffix)

    @staticmethod
    def _located(entry: Entry, fn, *args):
        try:
            return fn(*args)
        except ImageError as exc:
            file, field = entry.located(exc.field)
            raise ImageError(file, exc.problem, field=field) from None

    def close(self) -> None:
        if self._zip is not None:
            self._zip.close()
        if self._btf is not None:
            self._btf.close()

    def __enter__(self) -> Images:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
