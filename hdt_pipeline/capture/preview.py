"""A contact sheet of materials under a few telling conditions (``hdt bench capture``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..contact_sheet import contact_sheet
from ..progress import ProgressFn
from .render import render_conditions

#: (theta_view, phi_view, theta_light, phi_light) in degrees: the light from the
#: normal, from the four sides, grazing from two sides, and two oblique views.
PREVIEW_CONDITIONS_DEG = (
    (0, 0, 0, 0),
    (0, 0, 45, 0),
    (0, 0, 45, 90),
    (0, 0, 45, 180),
    (0, 0, 75, 0),
    (0, 0, 75, 225),
    (60, 0, 30, 180),
    (60, 90, 60, 90),
)


def condition_label(theta_v: float, phi_v: float, theta_l: float, phi_l: float) -> str:
    """Short label of a condition given in degrees: ``view 60/90  light 45/0``."""
    return f"view {theta_v:g}/{phi_v:g}  light {theta_l:g}/{phi_l:g}"


def preview_sheet(
    materials: Sequence[str],
    size: int,
    path: str | Path,
    seed: int = 0,
    conditions_deg: Sequence[Sequence[float]] = PREVIEW_CONDITIONS_DEG,
    progress: ProgressFn | None = None,
) -> Path:
    """Render each material under ``conditions_deg`` and write one row per material.

    Returns the PNG path (see :func:`hdt_pipeline.contact_sheet.contact_sheet`).
    """
    cond = np.radians(np.asarray(conditions_deg, dtype=np.float64))
    images, labels = [], []
    for name in materials:
        rendered = render_conditions(name, cond, size, seed, progress)
        images.extend(rendered)
        labels.extend(f"{name}: {condition_label(*c)}" for c in conditions_deg)
    title = (
        "exposure +log2(pi) stops (white Lambert lit from the normal = 1); theta/phi in degrees,"
        " phi from the u axis (right) counter-clockwise (90 = up)"
    )
    return contact_sheet(
        images,
        labels,
        path,
        columns=len(conditions_deg),
        title=title,
        exposure=float(np.log2(np.pi)),
    )
