"""UBO2003 and ATRIUM zip archives of the Bonn BTF database, read in place.

An archive holds one image per condition, named
``tl{theta_l:03} pl{phi_l:03} tv{theta_v:03} pv{phi_v:03}.jpg`` (UBO2003: 8-bit
sRGB-encoded JPEG) or ``.hdr`` (ATRIUM: Radiance HDR, linear), integer degrees,
possibly inside a folder (``btf-extractor`` reads the angles as the last 25
characters before the extension; an underscore instead of a space is accepted).
Other members (folders, text files) are ignored.

Checks (all before any pixel is decoded): every image member's name parses, the
angles are on the hemisphere, no condition appears twice, one encoding for the
whole archive, and no condition is missing. *Missing* is judged against a named
grid when the directions lie on one (``ubo81`` for UBO2003 and ATRIUM: the full
81 x 81 product, or ``ubo81-light`` when every view is at the normal); otherwise
against the full product of the view and light directions present. Rows are
ordered as that grid (view-major).

Decoding: one member at a time, from memory (:func:`decode_member`). An 8-bit
grey or RGB JPEG is decoded from its bytes by Pillow (libjpeg-turbo), which
gives the very values OpenImageIO gives the same file (``x * (1 / 255)`` of the
same 8-bit decode; ``tests/test_formats_bonn_zip.py`` checks every member).
Other members (HDR, and any other JPEG) go into a file in RAM
(:func:`memory_file`: tmpfs, else a memfd; nothing on disk) that OpenImageIO
reads, as its Python bindings take no in-memory reader (IOProxy); so archives
decode exactly as the same images in a folder do.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import re
import tempfile
import zipfile
from pathlib import Path, PurePosixPath
from zlib import error as zlib_error

import numpy as np
from PIL import ExifTags, Image, UnidentifiedImageError

from .. import grids, images
from ..colour_names import LINEAR_REC709, SRGB_REC709
from ..errors import FormatError, ImageError

#: Member extension -> OCIO colour space of its pixels as decoded.
ENCODINGS = {".jpg": SRGB_REC709, ".hdr": LINEAR_REC709}
_NAME = re.compile(r"^tl(\d{3})[ _]pl(\d{3})[ _]tv(\d{3})[ _]pv(\d{3})$")
#: Grids an archive's directions are matched against, in order.
KNOWN_SETS = ("ubo81", "ubo151", "paper127", "medium", "coarse")


def member_name(theta_v: float, phi_v: float, theta_l: float, phi_l: float, ext: str) -> str:
    """The Bonn file name of a condition given in degrees (rounded to integers)."""
    tl, pl, tv, pv = (round(a) for a in (theta_l, phi_l, theta_v, phi_v))
    return f"tl{tl:03} pl{pl:03} tv{tv:03} pv{pv:03}{ext}"


@dataclasses.dataclass(frozen=True)
class BonnArchive:
    """The checked listing of an archive.

    Attributes
    ----------
    path : the zip file
    members : member names, row i the image of condition i
    conditions : (n, 4) float64 radians (theta_view, phi_view, theta_light, phi_light)
    grid_name : the grid the conditions were checked against ("ubo81", "ubo81-light",
        ... or "product" for the product of the directions present)
    colorspace : OCIO name of the decoded pixels (sRGB-encoded for .jpg, linear for .hdr)
    ignored : members that are not condition images
    """

    path: str
    members: tuple[str, ...]
    conditions: np.ndarray
    grid_name: str
    colorspace: str
    ignored: tuple[str, ...]

    @property
    def n(self) -> int:
        return len(self.members)


def _open_zip(path: str) -> zipfile.ZipFile:
    if not Path(path).is_file():
        raise FormatError(path, "archive not found")
    try:
        return zipfile.ZipFile(path)
    except zipfile.BadZipFile as exc:
        raise FormatError(path, f"not a zip archive or truncated: {exc}", field="zip") from None


def _parse_members(path: str, names: list[str]) -> tuple[dict, list[str], str]:
    """{(tv, pv, tl, pl) degrees: member}, ignored members, extension; all name checks."""
    found: dict[tuple[int, int, int, int], str] = {}
    ignored = []
    ext = ""
    for name in names:
        pure = PurePosixPath(name)
        suffix = pure.suffix.lower()
        if name.endswith("/") or suffix not in ENCODINGS:
            ignored.append(name)
            continue
        m = _NAME.match(pure.stem)
        if m is None:
            raise FormatError(
                path,
                "image name does not match 'tl{theta_l:03} pl{phi_l:03} tv{theta_v:03} "
                "pv{phi_v:03}'",
                field=name,
            )
        tl, pl, tv, pv = (int(g) for g in m.groups())
        if max(tl, tv) > 90 or max(pl, pv) >= 360:
            raise FormatError(
                path, "angles off the hemisphere (theta <= 90, phi < 360 degrees)", field=name
            )
        if ext and suffix != ext:
            raise FormatError(
                path, f"mixes {ext} and {suffix} images; expected one encoding", field=name
            )
        ext = suffix
        key = (tv, 0 if tv == 0 else pv, tl, 0 if tl == 0 else pl)
        if key in found:
            raise FormatError(path, f"duplicate condition: also in {found[key]!r}", field=name)
        found[key] = name
    if not found:
        raise FormatError(
            path, "no images named 'tl... pl... tv... pv....jpg' or '.hdr'", field="zip"
        )
    return found, ignored, ext


def _expected_grid(views_deg: np.ndarray, lights_deg: np.ndarray) -> grids.Grid:
    """The named grid the directions (degrees) lie on, else the product of those present."""
    keys = {tuple(d) for d in np.round(np.concatenate([views_deg, lights_deg]), 3)}
    for name in KNOWN_SETS:
        ref_keys = {tuple(d) for d in np.round(np.degrees(grids.directions(name)), 3)}
        if keys <= ref_keys:
            light_only = views_deg.shape[0] == 1 and views_deg[0, 0] == 0.0
            return grids.grid(f"{name}-light" if light_only else name)
    return grids.product_grid(np.radians(views_deg), np.radians(lights_deg), "product")


def list_archive(path: str | Path) -> BonnArchive:
    """List and check a UBO2003 / ATRIUM archive without decoding any image.

    Raises
    ------
    FormatError : missing, truncated or non-zip file; a malformed or duplicate name
        (the member is the field); mixed encodings; missing conditions.
    """
    path = str(path)
    with _open_zip(path) as zf:
        found, ignored, ext = _parse_members(path, zf.namelist())
    rows = np.array(list(found), dtype=np.float64)
    views_deg = np.unique(rows[:, 0:2], axis=0)
    lights_deg = np.unique(rows[:, 2:4], axis=0)
    expected = _expected_grid(views_deg, lights_deg)
    members = []
    missing = []
    for c in np.degrees(expected.conditions):
        key = tuple(round(a) for a in c)
        if key in found:
            members.append(found[key])
        else:
            missing.append(member_name(*c, ext))
    if missing:
        raise FormatError(
            path,
            f"{len(missing)} of the {expected.n} conditions of grid {expected.name} missing, "
            f"e.g. {missing[0]!r}",
            field="conditions",
        )
    return BonnArchive(
        path=path,
        members=tuple(members),
        conditions=expected.conditions,
        grid_name=expected.name,
        colorspace=ENCODINGS[ext],
        ignored=tuple(ignored),
    )


def member_bytes(zf: zipfile.ZipFile, archive: str, name: str) -> bytes:
    """The bytes of member ``name`` (CRC-checked by zipfile).

    Raises
    ------
    FormatError : the member is corrupt in the archive (bad CRC, truncated), field ``name``.
    """
    try:
        return zf.read(name)
    except (zipfile.BadZipFile, EOFError, OSError, zlib_error) as exc:
        raise FormatError(archive, f"cannot read member: {exc}", field=name) from None


#: RAM-backed folder for decoded members (tmpfs); a memfd is used where it is missing.
SHM = Path("/dev/shm")


@contextlib.contextmanager
def memory_file(data: bytes, suffix: str = ""):
    """A path to ``data`` held in RAM, for readers that take a file name.

    A hidden file in ``/dev/shm`` (tmpfs: memory, not disk) named with ``suffix``,
    removed on exit: OpenImageIO opens it as fast as any file, where a memfd's
    ``/proc/self/fd/N`` path costs it about 0.5 ms more per open (``hdt bench
    formats``). Without a writable ``/dev/shm``, a memfd.
    """
    if SHM.is_dir() and os.access(SHM, os.W_OK):
        fd, name = tempfile.mkstemp(suffix=suffix, prefix=".hdt-member-", dir=SHM)
        try:
            with open(fd, "wb", closefd=True) as f:
                f.write(data)
            yield name
        finally:
            os.unlink(name)
        return
    fd = os.memfd_create("hdt-member", os.MFD_CLOEXEC)
    try:
        os.write(fd, data)
        yield f"/proc/self/fd/{fd}"
    finally:
        os.close(fd)


#: Pillow modes decoded in memory: 8-bit grey and RGB (OIIO reads them the same way).
_PILLOW_MODES = ("L", "RGB")
_INV255 = np.float32(1.0 / 255.0)


def _decode_jpeg(data: bytes, archive: str, name: str) -> np.ndarray | None:
    """An 8-bit grey or RGB JPEG's pixels, (H, W, C) float32 in [0, 1]; None for any other
    JPEG (left to OpenImageIO). Refuses a rotated EXIF orientation as
    :func:`hdt_pipeline.images.read_image` does."""
    try:
        with Image.open(io.BytesIO(data), formats=("JPEG",)) as im:
            if im.mode not in _PILLOW_MODES:
                return None
            if "exif" in im.info:  # parsing EXIF costs a tenth of a small decode: only if any
                orientation = im.getexif().get(ExifTags.Base.Orientation, 1)
                images.check_orientation(archive, int(orientation), field=name)
            im.load()
            px = np.asarray(im)
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise ImageError(
            archive, f"cannot decode image (truncated or corrupt): {exc}", field=name
        ) from None
    out = np.multiply(px, _INV255, dtype=np.float32)  # one pass: uint8 -> float32 * (1/255)
    return out[:, :, None] if out.ndim == 2 else out


def decode_member(data: bytes, archive: str, name: str) -> np.ndarray:
    """Member ``name``'s pixels from its bytes, (H, W, C) float32 as encoded, row 0 the top.

    Raises
    ------
    ImageError : the bytes do not decode as an image, or a rotated EXIF orientation
        (file ``archive``, field ``name``).
    """
    suffix = PurePosixPath(name).suffix.lower()
    if suffix == ".jpg":
        px = _decode_jpeg(data, archive, name)
        if px is not None:
            return px
    with memory_file(data, suffix) as mem:
        try:
            return images.read_image(mem)
        except ImageError as exc:
            raise ImageError(archive, exc.problem, field=name) from None


class BonnZip:
    """An archive opened for reading (``with BonnZip(path) as z: z.read(i)``).

    Attributes
    ----------
    listing : :class:`BonnArchive` (members, conditions, grid, colour space)
    """

    def __init__(self, path: str | Path) -> None:
        self.listing = list_archive(path)
        self._zip = _open_zip(self.listing.path)

    @property
    def conditions(self) -> np.ndarray:
        return self.listing.conditions

    def read(self, index: int) -> np.ndarray:
        """Condition ``index``'s image, (H, W, C) float32 as encoded (see ``listing.colorspace``).

        Raises
        ------
        FormatError : the member is corrupt in the archive (bad CRC, truncated).
        ImageError : the member's bytes do not decode as an image.
        """
        name = self.listing.members[index]
        data = member_bytes(self._zip, self.listing.path, name)
        return decode_member(data, self.listing.path, name)

    def close(self) -> None:
        self._zip.close()

    def __enter__(self) -> BonnZip:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
