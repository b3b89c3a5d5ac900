"""Resampling captures to an analysis resolution with a named filter (OpenImageIO).

``--size N`` scales the longer side to ``N`` pixels and the shorter side in
proportion (rounded, at least 1): a square capture becomes ``N x N``. The
filter runs on scene-linear values (after the conversion to the working
space), so averaging is physically meaningful.
"""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio

from ..errors import ImageError
from .params import DEFAULT_FILTER


def target_shape(height: int, width: int, size: int) -> tuple[int, int]:
    """(height, width) after scaling the longer side to ``size``; ``size`` 0 keeps both."""
    if size == 0:
        return height, width
    longer = max(height, width)
    return (
        max(1, round(height * size / longer)),
        max(1, round(width * size / longer)),
    )


def resample(
    pixels: np.ndarray, shape: tuple[int, int], filter_name: str = DEFAULT_FILTER
) -> np.ndarray:
    """Resize (H, W, C) float32 pixels to ``shape`` = (height, width) with ``filter_name``.

    Runs single-threaded (callers parallelise over images). Returns a new
    (height, width, C) float32 array; the input itself when the shape is unchanged.
    """
    h, w, c = pixels.shape
    if (h, w) == tuple(shape):
        return pixels
    src = oiio.ImageBuf(oiio.ImageSpec(w, h, c, oiio.FLOAT))
    src.set_pixels(oiio.ROI(), np.ascontiguousarray(pixels, dtype=np.float32))
    roi = oiio.ROI(0, shape[1], 0, shape[0], 0, 1, 0, c)
    dst = oiio.ImageBufAlgo.resize(src, filtername=filter_name, roi=roi, nthreads=1)
    if dst.has_error:
        raise ImageError(None, f"resampling failed: {dst.geterror()}", field="size")
    return np.asarray(dst.get_pixels(oiio.FLOAT), dtype=np.float32).reshape(shape[0], shape[1], c)
