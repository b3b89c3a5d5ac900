"""Write a rendered frame: a float EXR in the working space and an 8-bit PNG
through an OCIO display/view transform, both tagged with their colour space.

An unknown display or view fails before anything is written, and a failure
after the EXR's write started (the PNG's pixels are converted and the PNG is
written meanwhile) removes the files of the same call, so a call leaves both
files or neither. The files carry a fixed ``DateTime``, so the same frame gives
the same bytes.
"""

from __future__ import annotations

import contextlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .. import __version__
from ..colour import load_config, to_display
from ..errors import InputError
from ..images import write_image

#: Fixed metadata: OIIO would stamp the current time, making equal frames differ in bytes.
METADATA = {"DateTime": "2000:01:01 00:00:00", "Software": f"hdt_pipeline {__version__} render"}


def display_colorspace(display: str, view: str, config: str) -> str:
    """The colour space a display/view pair encodes to (the PNG's tag).

    Raises
    ------
    InputError : the config has no such display or view.
    """
    cfg = load_config(config)
    if display not in cfg.getDisplays():
        raise InputError("--display", f"unknown display {display!r}", field="display")
    if view not in cfg.getViews(display):
        raise InputError("--view", f"display {display!r} has no view {view!r}", field="view")
    name = cfg.getDisplayViewColorSpaceName(display, view)
    # "<USE_DISPLAY_NAME>" (and views through a view transform) encode to the display's space
    return name if cfg.getColorSpace(name) is not None else display


#: Pixels a display transform converts at a time (bounds the PNG's extra memory).
DISPLAY_CHUNK = 2**17


class DisplayRows:
    """The PNG's pixels: scene-linear RGBA rows -> display-encoded RGBA (H, W, 4) float32
    in [0, 1], converted as the rows are handed over, beside whatever comes next.

    :meth:`add` hands over rows of the image (final from then on); ``workers``
    threads convert them in bands of about DISPLAY_CHUNK pixels (OCIO releases the
    interpreter lock), so a renderer's bands are converted while it draws the next;
    :meth:`result` waits for them. The transform is per pixel, so the bytes depend
    neither on the bands nor on the threads. A context manager: leaving it stops the
    conversions not started yet.

    Raises
    ------
    InputError : on creation, the config has no such display or view.
    """

    def __init__(
        self,
        size: tuple[int, int],
        colorspace: str,
        display: str,
        view: str,
        config: str,
        workers: int = 1,
    ) -> None:
        #: the colour space the pixels encode to (the PNG's tag)
        self.colorspace = display_colorspace(display, view, config)
        self._transform = (colorspace, display, view, config)
        self._out = np.empty((*size, 4), np.float32)
        self._pool = ThreadPoolExecutor(max(1, workers), thread_name_prefix="hdt-display")
        self._bands: list = []

    def __enter__(self) -> DisplayRows:
        return self

    def __exit__(self, *exc) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def _convert(self, image: np.ndarray, row0: int, row1: int) -> None:
        part = image[row0:row1]
        self._out[row0:row1, :, :3] = to_display(part[..., :3], *self._transform)
        self._out[row0:row1, :, 3] = part[..., 3]

    def add(self, image: np.ndarray, row0: int, row1: int) -> None:
        """Start converting rows [row0, row1) of ``image`` (H, W, 4) float32 scene-linear;
        the caller leaves them unchanged from now on."""
        rows = max(1, DISPLAY_CHUNK // max(image.shape[1], 1))
        for r in range(row0, row1, rows):
            self._bands.append(self._pool.submit(self._convert, image, r, min(r + rows, row1)))

    def result(self) -> np.ndarray:
        """(H, W, 4) float32 the display-encoded pixels, once every row added is converted
        (a failed conversion raises here)."""
        for band in self._bands:
            band.result()
        return self._out


def png_pixels(
    image: np.ndarray, colorspace: str, display: str, view: str, config: str, workers: int = 1
) -> np.ndarray:
    """RGBA (H, W, 4) scene-linear -> display-encoded RGBA float32 in [0, 1]
    (:class:`DisplayRows` of the whole image)."""
    with DisplayRows(image.shape[:2], colorspace, display, view, config, workers) as rows:
        rows.add(image, 0, image.shape[0])
        return rows.result()


def write_outputs(
    image: np.ndarray,
    colorspace: str,
    out_exr: str | Path,
    out_png: str | Path | None,
    config: str,
    display: str,
    view: str,
    workers: int = 1,
    converted: DisplayRows | None = None,
) -> dict:
    """Write the EXR (float RGBA) and the optional PNG; returns their paths.

    The EXR is written in a thread while ``workers`` threads convert the PNG's
    pixels (:func:`png_pixels`; OpenImageIO and OCIO release the interpreter lock),
    or while the conversions of ``converted`` finish (every row of ``image`` added to
    it, with this display and view), and while the PNG is written; a failure of
    either removes the other.
    """
    png_cs = display_colorspace(display, view, config) if out_png is not None else None
    written: list[Path] = []  # the PNG, once written
    with ThreadPoolExecutor(1, thread_name_prefix="hdt-exr") as pool:
        exr = pool.submit(
            write_image, out_exr, image, colorspace, "float", config=config, attributes=METADATA
        )
        try:
            if out_png is not None:
                png = (
                    converted.result()
                    if converted is not None
                    else png_pixels(image, colorspace, display, view, config, workers)
                )
                written.append(
                    write_image(out_png, png, png_cs, "uint8", config=config, attributes=METADATA)
                )
            exr_path = exr.result()
        except BaseException:
            if not exr.cancel():  # started: remove what it wrote (a failed write left nothing)
                with contextlib.suppress(Exception):
                    Path(exr.result()).unlink(missing_ok=True)
            for path in written:
                path.unlink(missing_ok=True)
            raise
    return {"out": str(exr_path), "png": str(written[0]) if written else None}
