"""Image files through OpenImageIO: read as float32, write tagged and atomically.

Every image the toolkit writes carries its colour space in ``oiio:ColorSpace``
and a matching ``colorInteropID`` (or none): OIIO can leave a stale interop
ID behind that EXR readers prefer over ``oiio:ColorSpace``, so it is always set
or erased explicitly here.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from . import atomic
from .colour import interop_id
from .colour_names import DEFAULT_CONFIG
from .errors import ImageError
from .pixel_types import PIXEL_TYPES

#: file dtype name -> OIIO type (``oiio.HALF``, ``oiio.FLOAT``, ``oiio.UINT8``, ``oiio.UINT16``)
FILE_TYPES = {name: getattr(oiio, name.upper()) for name in PIXEL_TYPES}
#: zlib level of the PNGs written: 1 encodes a 1024 x 1024 render 3x faster than
#: OIIO's default 6 (0.24 s against 0.72 s of CPU) for a file 10 % larger.
PNG_COMPRESSION = 1


@dataclasses.dataclass(frozen=True)
class ImageInfo:
    """What :func:`read_info` reports of a file without decoding its pixels."""

    path: str
    width: int
    height: int
    channels: int
    format: str  # OIIO format name, e.g. "openexr"
    dtype: str  # pixel data type in the file, e.g. "half", "uint8"
    colorspace: str  # the file's oiio:ColorSpace tag, "" if none
    channel_names: tuple[str, ...] = ()  # e.g. ("R", "G", "B", "A"), ("diffuse.R", ...)
    alpha_channel: int = -1  # index of the alpha channel as OIIO reports it, -1 if none


def _one_line(text: str) -> str:
    """OpenImageIO's error text (often several repeated lines) as one line."""
    lines = dict.fromkeys(line.strip() for line in text.splitlines() if line.strip())
    return "; ".join(lines)


def _open(path: str) -> oiio.ImageInput:
    """An open ImageInput, or ImageError for a missing or unreadable file."""
    if not os.path.isfile(path):
        raise ImageError(path, "file not found")
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise ImageError(
            path, f"cannot read image: {_one_line(oiio.geterror()) or 'unknown format'}"
        )
    return inp


def check_orientation(path: str, orientation: int, field: str = "Orientation") -> None:
    """Refuse an EXIF orientation other than 1 (upright): the pixels are stored rotated
    or mirrored (ImageError naming ``field``)."""
    if orientation != 1:
        raise ImageError(
            path,
            f"EXIF orientation {orientation}: the pixels are stored rotated or mirrored; "
            "expected 1 (upright): rotate the image upright first",
            field=field,
        )


def _check_layout(path: str, spec: oiio.ImageSpec) -> None:
    """Refuse an image whose pixels would not land where they belong.

    Policy: an image is placed nowhere but where it lies, so two cases are errors:

    - a data window that is not the display window (EXR allows a smaller or
      shifted one): the same texel would land at different places in different
      captures; crop or pad the image to its display window first;
    - an EXIF orientation other than 1 (upright), as cameras write: the pixels
      are stored rotated or mirrored; rotate them upright first.
    """
    check_orientation(path, spec.get_int_attribute("Orientation", 1))
    data = (spec.x, spec.y, spec.width, spec.height)
    display = (spec.full_x, spec.full_y, spec.full_width, spec.full_height)
    if data != display:
        raise ImageError(
            path,
            f"data window {spec.width}x{spec.height} at ({spec.x}, {spec.y}) is not the display "
            f"window {spec.full_width}x{spec.full_height} at ({spec.full_x}, {spec.full_y}); "
            "expected them equal (crop or pad the image to its display window)",
            field="dataWindow",
        )


def read_info(path: str | Path) -> ImageInfo:
    """Header of an image file.

    Raises
    ------
    ImageError : missing or unreadable file.
    """
    path = str(path)
    inp = _open(path)
    try:
        spec = inp.spec()
        _check_layout(path, spec)
        return ImageInfo(
            path=path,
            width=spec.width,
            height=spec.height,
            channels=spec.nchannels,
            format=inp.format_name(),
            dtype=str(spec.format),
            colorspace=spec.get_string_attribute("oiio:ColorSpace", ""),
            channel_names=tuple(spec.channelnames),
            alpha_channel=int(spec.alpha_channel),
        )
    finally:
        inp.close()


def _all_half(spec: oiio.ImageSpec) -> bool:
    return spec.format == oiio.HALF and all(f == oiio.HALF for f in spec.channelformats)


def read_image(
    path: str | Path, keep_half: bool = False, channels: tuple[int, ...] | None = None
) -> np.ndarray:
    """Pixels of an image file, (H, W, C) float32, row 0 = the top row.

    Integer files are normalised to [0, 1]; no colour conversion is done.
    ``keep_half``: a file whose every channel is half comes back as float16,
    undecoded (cheaper than float32 when the caller stays in half).
    ``channels``: the file's channel indices to return, in that order (default: all).

    Raises
    ------
    ImageError : missing, unreadable or truncated file; a data window that is not
        the display window, an EXIF orientation other than upright (:func:`_check_layout`).
    """
    path = str(path)
    inp = _open(path)
    try:
        spec = inp.spec()
        _check_layout(path, spec)
        dtype = np.float16 if keep_half and _all_half(spec) else np.float32
        pixels = inp.read_image("half" if dtype == np.float16 else "float")
        err = inp.geterror()
    finally:
        inp.close()
    if pixels is None or err:
        raise ImageError(path, f"cannot decode image (truncated or corrupt): {_one_line(err)}")
    pixels = np.asarray(pixels, dtype=dtype)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    if channels is not None and tuple(channels) != tuple(range(pixels.shape[2])):
        pixels = np.ascontiguousarray(pixels[:, :, list(channels)])
    return pixels


#: Order of the colour channels of a layer by their suffix (others keep the file's order).
_CHANNEL_ORDER = {"R": 0, "G": 1, "B": 2, "Y": 0, "A": 3}


def layers(names: tuple[str, ...]) -> tuple[str, ...]:
    """The layer names of channel names ``diffuse.R, specular.G, ...`` (sorted; "" unlayered)."""
    return tuple(sorted({n.rsplit(".", 1)[0] if "." in n else "" for n in names}))


def layer_channels(
    path: str, names: tuple[str, ...], layer: str | None, field: str = "channels"
) -> tuple[int, ...]:
    """Indices of the channels of ``layer`` in a file's channel ``names``, R, G, B, A first.

    ``layer`` None (or "") takes the unlayered channels (``R, G, B[, A]``, ``Y``);
    a file holding only layered channels must then have exactly one layer.

    Raises
    ------
    ImageError : no such layer, or several layers and none picked (``field`` names
        where the choice is made: ``--channels`` or the manifest's ``channels``).
    """
    found = layers(names)
    want = layer or ""
    if not want and "" not in found:
        if len(found) > 1:
            raise ImageError(
                path,
                f"layered image with layers {', '.join(found)}: pick one with --channels "
                'NAME (or the manifest\'s "channels")',
                field="channels",
            )
        want = found[0]
    if want not in found:
        raise ImageError(
            path,
            f"no layer {want!r}; the file has {', '.join(repr(n) for n in found)}",
            field=field,
        )
    idx = [i for i, n in enumerate(names) if (n.rsplit(".", 1)[0] if "." in n else "") == want]
    return tuple(sorted(idx, key=lambda i: (_CHANNEL_ORDER.get(names[i].rsplit(".", 1)[-1], 9), i)))


def write_image(
    path: str | Path,
    pixels: np.ndarray,
    colorspace: str,
    dtype: str = "half",
    *,
    config: str = DEFAULT_CONFIG,
    attributes: dict[str, str] | None = None,
    in_place: bool = False,
) -> Path:
    """Write (H, W, C) pixels, tagged with ``colorspace``, atomically.

    Parameters
    ----------
    path : target file; its extension picks the format (.exr, .png, .tif, ...)
    pixels : (H, W, C) or (H, W) float array, already encoded for ``colorspace``
        (integer dtypes take values in [0, 1])
    colorspace : OCIO name written into ``oiio:ColorSpace``
    dtype : "half", "float", "uint8" or "uint16" (the file's pixel type)
    attributes : extra string metadata
    in_place : ``path`` is already a temporary of an enclosing
        :func:`~hdt_pipeline.atomic.writing` (its temporary file, or a file in its
        temporary folder): written directly
    """
    path = Path(path)
    px = np.asarray(pixels, dtype=np.float32)
    if px.ndim == 2:
        px = px[:, :, None]
    h, w, c = px.shape
    if dtype not in FILE_TYPES:
        raise ImageError(str(path), f"unknown file pixel type {dtype!r}")
    spec = oiio.ImageSpec(w, h, c, FILE_TYPES[dtype])
    spec.attribute("oiio:ColorSpace", colorspace)
    iid = interop_id(colorspace, config)
    if iid:
        spec.attribute("colorInteropID", iid)
    else:
        spec.erase_attribute("colorInteropID")
    if path.suffix.lower() == ".exr":
        spec.attribute("compression", "zip")
    elif path.suffix.lower() == ".png":
        spec.attribute("png:compressionLevel", PNG_COMPRESSION)
    for k, v in (attributes or {}).items():
        spec.attribute(k, v)
    with atomic.writing(path, in_place=in_place) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None:
            raise ImageError(str(path), f"cannot write this format: {_one_line(oiio.geterror())}")
        try:
            ok = out.open(str(tmp), spec) and out.write_image(np.ascontiguousarray(px))
            err = out.geterror()
        finally:
            out.close()
        if not ok:
            raise ImageError(str(path), f"cannot write image: {_one_line(err)}")
    return path
