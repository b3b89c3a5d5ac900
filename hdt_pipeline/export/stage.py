"""Export: one condition of a store (captured or synthesized) out as a tagged image.

The texels go from the store's working space to the requested colour space
(PyOpenColorIO, the store's own config) and are written by
:func:`hdt_pipeline.images.write_image`, which tags the file with
``oiio:ColorSpace`` and a matching ``colorInteropID``.

Defaults by file type
---------------------
The file's pixel type (``bit_depth``) defaults by extension: ``.exr`` half
(float for a float32 store), ``.hdr`` float, ``.png`` and ``.tif`` 16-bit,
``.jpg`` 8-bit. The colour space defaults to the working space for ``.exr``,
``colour_names.LINEAR_REC709`` for ``.hdr`` (the only one RGBE files declare) and
``colour_names.SRGB_REC709`` otherwise. Integer pixels are clipped to [0, 1] (the
summary reports the clipped fraction).

Tags that survive
-----------------
Formats differ in what colour space they can declare: EXR any (string
attributes), PNG those with a cICP code (not ACEScg), TIFF and JPEG only sRGB,
HDR only linear Rec.709. The image is therefore written to a hidden temporary,
its tag read back, and renamed into place only if OIIO reports the intended
colour space (``oiio:ColorSpace``, and ``colorInteropID`` where present);
otherwise the export fails naming a format that can hold it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from .. import atomic
from ..colour import canonical_colorspace, convert, interop_id, load_config
from ..colour_names import LINEAR_REC709, SRGB_REC709
from ..errors import ImageError, InputError, ParameterError
from ..grids import angular_distance, to_vector
from ..images import write_image
from ..pixel_types import PIXEL_TYPES
from ..progress import ProgressFn, report
from ..store import Store, open_store
from ..tiles import tile_conditions
from .params import ExportParams

#: extension -> default file pixel type
DEFAULT_BIT_DEPTH = {
    ".exr": "half",
    ".hdr": "float",
    ".png": "uint16",
    ".tif": "uint16",
    ".tiff": "uint16",
    ".jpg": "uint8",
    ".jpeg": "uint8",
}
FLOAT_TYPES = ("half", "float")
#: Pixel types each format can hold.
ALLOWED_BIT_DEPTHS = {
    ".exr": ("half", "float"),
    ".hdr": ("float",),
    ".png": ("uint8", "uint16"),
    ".tif": PIXEL_TYPES,
    ".tiff": PIXEL_TYPES,
    ".jpg": ("uint8",),
    ".jpeg": ("uint8",),
}


def _degrees(row: np.ndarray) -> str:
    return ",".join(f"{v:g}" for v in np.round(np.degrees(row), 4))


def find_condition(store: Store, angles_deg: tuple[float, float, float, float]) -> int:
    """Index of the condition at (theta_v, phi_v, theta_l, phi_l) degrees.

    Angles match to ``grids.ANGLE_DECIMALS_DEG`` decimals (phi wrapped, and free
    at theta 0).

    Raises
    ------
    ParameterError : no such condition (on ``condition``); the message names the
        nearest one (smallest sum of the view and light angular distances).
    """
    rad = np.radians(np.asarray(angles_deg, dtype=np.float64))
    grid = store.grid
    idx = grid.find(*rad)
    if idx >= 0:
        return idx
    c = grid.conditions
    dist = angular_distance(
        to_vector(c[:, 0], c[:, 1]), to_vector(rad[0], rad[1])
    ) + angular_distance(to_vector(c[:, 2], c[:, 3]), to_vector(rad[2], rad[3]))
    near = int(np.argmin(dist))
    raise ParameterError(
        "condition",
        f"no condition at {','.join(f'{a:g}' for a in angles_deg)} deg in {store.path}; "
        f"nearest is {near} ({_degrees(c[near])})",
    )


def _bit_depth(out: Path, params: ExportParams, store: Store) -> str:
    ext = out.suffix.lower()
    if ext not in DEFAULT_BIT_DEPTH:
        raise InputError(
            str(out), f"unsupported image format; expected one of {', '.join(DEFAULT_BIT_DEPTH)}"
        )
    depth = params.bit_depth or DEFAULT_BIT_DEPTH[ext]
    if ext == ".exr" and params.bit_depth is None and store.dtype == "float32":
        depth = "float"
    if depth not in ALLOWED_BIT_DEPTHS[ext]:
        raise InputError(
            str(out),
            f"{ext} cannot hold {depth} pixels; expected one of "
            + ", ".join(ALLOWED_BIT_DEPTHS[ext]),
            field="bit_depth",
        )
    return depth


def recorded_colorspace(path: str | Path) -> tuple[str, str]:
    """The colour-space tags OIIO reads from a file: (``oiio:ColorSpace``, ``colorInteropID``)."""
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ImageError(str(path), f"cannot read image: {oiio.geterror().strip()}")
    try:
        spec = inp.spec()
        return (
            spec.get_string_attribute("oiio:ColorSpace", ""),
            spec.get_string_attribute("colorInteropID", ""),
        )
    finally:
        inp.close()


def write_tagged(out: Path, pixels: np.ndarray, colorspace: str, depth: str, config: str) -> None:
    """Write ``pixels`` tagged ``colorspace``; rename into place only if the tag reads back.

    Raises
    ------
    InputError : the format cannot declare ``colorspace`` (nothing is left on disk).
    """
    with atomic.writing(out) as tmp:
        write_image(tmp, pixels, colorspace, depth, config=config, in_place=True)
        tag, iid = recorded_colorspace(tmp)
        read_back = load_config(config).getColorSpace(tag) if tag else None
        ok = read_back is not None and read_back.getName() == colorspace
        if not ok or iid not in ("", interop_id(colorspace, config)):
            fmt = out.suffix.lower().lstrip(".").upper()
            seen = repr(tag) if tag else "untagged"
            raise InputError(
                str(out),
                f"{fmt} files cannot declare {colorspace!r} (it reads back as {seen});"
                " write .exr, or pick a --colorspace the format declares",
                field="colorspace",
            )


def export(
    store_path: str | Path,
    params: ExportParams,
    out: str | Path,
    progress: ProgressFn | None = None,
) -> dict:
    """Write one condition of a store as an image tagged with its colour space
    (``params.format == "btf"``: the whole store as a factorized ``.btf``, :mod:`.btf`).

    Parameters
    ----------
    store_path : the ``STORE.hdt``
    params : :class:`ExportParams`: the condition (index, or (theta_v, phi_v,
        theta_l, phi_l) degrees, exact match), colour space, synthesis, pixel type
    out : image file; the extension picks the format (.exr .hdr .png .tif .jpg)
    progress : called once the image is written

    Returns
    -------
    JSON-ready summary: file, condition index and angles, colour space, pixel type.

    Raises
    ------
    InputError (or a subclass) : missing store or synthesis, unknown condition,
        colour space or format.
    """
    if params.format == "btf":
        from .btf import export_btf

        return export_btf(store_path, params, out, progress)
    out = Path(out)
    store = open_store(store_path)
    config = store.attrs["colorspace"]["config"]
    working = store.attrs["colorspace"]["working"]
    depth = _bit_depth(out, params, store)
    if params.colorspace is None:
        colorspace = {".exr": working, ".hdr": LINEAR_REC709}.get(out.suffix.lower(), SRGB_REC709)
    else:
        colorspace = canonical_colorspace(params.colorspace, config, where="--colorspace")
    if isinstance(params.condition, int):
        if params.condition >= store.n:
            raise ParameterError(
                "condition", f"index {params.condition} out of range [0, {store.n})"
            )
        index = params.condition
    else:
        index = find_condition(store, params.condition)
    pixels = convert(tile_conditions(store, params.synthesis, index), working, colorspace, config)
    clipped = 0.0
    if depth not in FLOAT_TYPES:
        outside = (pixels < 0.0) | (pixels > 1.0)
        clipped = float(outside.mean())
        pixels = np.clip(pixels, 0.0, 1.0)
    write_tagged(out, pixels, colorspace, depth, config)
    report(progress, 1, 1, out.name)
    return {
        "file": str(out),
        "store": str(store.path),
        "condition": index,
        "angles_deg": [round(float(v), 4) for v in np.degrees(store.conditions[index])],
        "synthesis": params.synthesis or "none",
        "colorspace": colorspace,
        "bit_depth": depth,
        "shape": list(pixels.shape),
        "clipped_fraction": round(clipped, 6),
    }
