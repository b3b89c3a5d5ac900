"""Write a rendered frame: a float EXR in the working space and an 8-bit PNG
through an OCIO display/view transform, both tagged with their colour space.

The PNG pixels are computed before anything is written (an unknown display or
view fails first), and a failed PNG write removes the EXR of the same call, so
a call leaves both files or neither. The files carry a fixed ``DateTime``, so
the same frame gives the same bytes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import __version__
from ..colour import load_config, to_display
from ..errors import ImageError, InputError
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


def png_pixels(image: np.ndarray, colorspace: str, display: str, view: str, config: str):
    """RGBA (H, W, 4) scene-linear -> display-encoded RGBA float32 in [0, 1]."""
    rgb = to_display(image[..., :3], colorspace, display, view, config)
    return np.concatenate([rgb, image[..., 3:4]], axis=-1)


def write_outputs(
    image: np.ndarray,
    colorspace: str,
    out_exr: str | Path,
    out_png: str | Path | None,
    config: str,
    display: str,
    view: str,
) -> dict:
    """Write the EXR (float RGBA) and the optional PNG; returns their paths."""
    png = None
    if out_png is not None:
        png_cs = display_colorspace(display, view, config)
        png = png_pixels(image, colorspace, display, view, config)
    exr_path = write_image(out_exr, image, colorspace, "float", config=config, attributes=METADATA)
    out = {"out": str(exr_path), "png": None}
    if png is not None:
        try:
            out["png"] = str(
                write_image(out_png, png, png_cs, "uint8", config=config, attributes=METADATA)
            )
        except ImageError:
            Path(exr_path).unlink(missing_ok=True)
            raise
    return out
