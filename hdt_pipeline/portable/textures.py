"""Tiled, mip-mapped EXR textures (OpenImageIO's ``make_texture``), tagged, written atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from .. import atomic
from ..colour import interop_id
from ..errors import ImageError

#: tile edge of every texture (texels)
TILE = 64
#: the tag of textures that hold numbers, not colours (indices, weights, positions)
DATA_COLORSPACE = "Raw"
#: the DateTime written (make_texture would write the clock: the files must not depend on it)
FIXED_DATETIME = "1970:01:01 00:00:00"


def write_texture(
    path: str | Path,
    pixels: np.ndarray,
    colorspace: str,
    dtype: str,
) -> Path:
    """Write (H, W, C) pixels as a tiled mip-mapped zip EXR, atomically.

    ``colorspace`` goes to ``oiio:ColorSpace`` (and its interop ID to
    ``colorInteropID``, or none); ``dtype`` is "half" or "float". The mip
    levels are box-filtered; readers of index and weight textures sample level 0.
    """
    path = Path(path)
    px = np.ascontiguousarray(pixels, dtype=np.float32)
    h, w, c = px.shape
    spec = oiio.ImageSpec(w, h, c, oiio.FLOAT)
    spec.attribute("DateTime", FIXED_DATETIME)
    src = oiio.ImageBuf(spec)
    src.set_pixels(oiio.ROI(), px)
    config = oiio.ImageSpec(w, h, c, oiio.HALF if dtype == "half" else oiio.FLOAT)
    config.tile_width = config.tile_height = TILE
    config.attribute("compression", "zip")
    config.attribute("maketx:filtername", "box")
    config.attribute("maketx:fixnan", "none")
    config.attribute("DateTime", FIXED_DATETIME)
    config.attribute("oiio:ColorSpace", colorspace)
    iid = interop_id(colorspace)
    if iid:
        config.attribute("colorInteropID", iid)
    with atomic.writing(path) as tmp:
        ok = oiio.ImageBufAlgo.make_texture(oiio.MakeTxTexture, src, str(tmp), config)
        if not ok:
            raise ImageError(str(path), f"cannot write texture: {oiio.geterror()}")
    return path
