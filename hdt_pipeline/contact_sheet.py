"""Contact sheets: a labelled grid of scene-linear images, written as one PNG.

Used to look at captures (a material under a few conditions) and at synthesis
results (exemplar next to tiles). Images go through the OCIO display/view
transform of :func:`hdt_pipeline.colour.to_display`; the PNG is display-referred
(sRGB display) and says so in its metadata.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import atomic
from .colour import to_display
from .colour_names import DEFAULT_CONFIG, DEFAULT_DISPLAY, DEFAULT_VIEW, LINEAR_REC709
from .errors import InputError


def contact_sheet(
    images: Sequence[np.ndarray],
    labels: Sequence[str],
    path: str | Path,
    *,
    colorspace: str = LINEAR_REC709,
    columns: int | None = None,
    title: str | None = None,
    exposure: float = 0.0,
    cell_inches: float = 2.0,
    config: str = DEFAULT_CONFIG,
) -> Path:
    """Write a grid of images with a label under each, as a PNG (atomically).

    Parameters
    ----------
    images : sequence of (H, W, 3) or (H, W, 1) / (H, W) float arrays, scene-linear in
        ``colorspace``; sizes may differ (each cell is scaled to fit, aspect kept)
    labels : one string per image
    path : the PNG to write
    colorspace : OCIO name of the images' colour space
    columns : cells per row (default: about square)
    title : optional line above the grid
    exposure : stops applied before the display transform
    cell_inches : width of a cell (at 100 dpi)
    config : OCIO config

    Returns
    -------
    Path of the PNG.

    Raises
    ------
    InputError : no images, labels of another count, or an image of a bad shape.
    """
    path = Path(path)
    _check_labels(images, labels, path)
    shown = [
        display_image(img, colorspace, exposure, config, k, path) for k, img in enumerate(images)
    ]
    return write_sheet(shown, labels, path, columns=columns, title=title, cell_inches=cell_inches)


def _check_labels(images: Sequence, labels: Sequence[str], path: Path) -> None:
    if len(images) == 0 or len(images) != len(labels):
        raise InputError(
            str(path), f"need one label per image, got {len(images)} images, {len(labels)} labels"
        )


def write_sheet(
    shown: Sequence[np.ndarray],
    labels: Sequence[str],
    path: str | Path,
    *,
    columns: int | None = None,
    title: str | None = None,
    cell_inches: float = 2.0,
) -> Path:
    """Write the grid of images already through the display transform (atomically).

    ``shown``: (H, W, 3) float32 in [0, 1], as :func:`display_image` returns them;
    the other parameters as :func:`contact_sheet` takes them. Returns the PNG's path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    _check_labels(shown, labels, path)
    cols = columns or math.ceil(math.sqrt(len(shown)))
    rows = math.ceil(len(shown) / cols)
    top = 0.35 if title else 0.0
    fig = Figure(figsize=(cols * cell_inches, rows * (cell_inches + 0.3) + top), dpi=100)
    FigureCanvasAgg(fig)
    for k, (img, label) in enumerate(zip(shown, labels, strict=True)):
        ax = fig.add_subplot(rows, cols, k + 1)
        ax.imshow(img, interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel(label, fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    meta = {"Description": f"display-referred: {DEFAULT_DISPLAY} / {DEFAULT_VIEW}"}
    fig.savefig(buf, format="png", metadata=meta)
    atomic.write_bytes(path, buf.getvalue())
    return path


def display_image(
    img: np.ndarray,
    colorspace: str = LINEAR_REC709,
    exposure: float = 0.0,
    config: str = DEFAULT_CONFIG,
    k: int = 0,
    path: Path | None = None,
) -> np.ndarray:
    """One scene-linear image through the display transform: (H, W, 3) float32 in [0, 1].

    ``img`` as :func:`contact_sheet` takes one; ``k`` and ``path`` name it in the
    error. The transform works pixel by pixel, so a display-referred image may be
    rearranged afterwards (a tile gathered from its exemplar's displayed texels is
    the displayed tile).

    Raises
    ------
    InputError : a shape other than (H, W), (H, W, 1) or (H, W, 3).
    """
    px = np.asarray(img, dtype=np.float32)
    if px.ndim == 2:
        px = px[:, :, None]
    if px.ndim != 3 or px.shape[2] not in (1, 3):
        raise InputError(str(path), f"image {k}: expected (H, W, 3) or (H, W), got {px.shape}")
    if px.shape[2] == 1:
        px = np.repeat(px, 3, axis=2)
    return to_display(px * np.float32(2.0**exposure), colorspace, config=config)
