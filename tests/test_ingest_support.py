"""Helpers shared by test_ingest*.py and test_export*.py: small captures written in tmp_path.

(No tests here; the name keeps the file with the ingest tests.)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hdt_pipeline import colour_names, images

#: A few conditions (theta_v, phi_v, theta_l, phi_l) in degrees.
CONDITIONS_DEG = [
    (0.0, 0.0, 0.0, 0.0),
    (0.0, 0.0, 30.0, 0.0),
    (0.0, 0.0, 30.0, 120.0),
    (30.0, 60.0, 30.0, 240.0),
    (30.0, 60.0, 60.0, 300.0),
]


def bonn(angles_deg, ext: str) -> str:
    """Bonn/UTIA file name of (theta_v, phi_v, theta_l, phi_l) degrees."""
    tv, pv, tl, pl = (f"{a:03.0f}" for a in angles_deg)
    return f"tl{tl}_pl{pl}_tv{tv}_pv{pv}.{ext}"


def random_images(rng: np.random.Generator, n: int, shape=(12, 16, 3), hi=1.0) -> list[np.ndarray]:
    """n images of uniform values in [0, hi): (H, W, C) float32 each."""
    return [(rng.random(shape) * hi).astype(np.float32) for _ in range(n)]


def write_capture(
    folder: Path,
    pixels: list[np.ndarray],
    conditions_deg=None,
    *,
    colorspace: str = colour_names.LINEAR_REC709,
    ext: str = "exr",
    dtype: str = "half",
    extra: list[dict] | None = None,
    manifest: bool = True,
    **top,
) -> Path:
    """Write images (Bonn-named) and, if asked, a ``capture.json``; return the manifest/folder.

    ``extra[i]`` adds keys to image i's manifest entry (``colorspace``, ``exposure``);
    ``top`` adds top-level keys (``grid``, ``material``, ``ocio_config``).
    """
    folder.mkdir(parents=True, exist_ok=True)
    conditions_deg = conditions_deg or CONDITIONS_DEG[: len(pixels)]
    entries = []
    for i, (px, angles) in enumerate(zip(pixels, conditions_deg, strict=True)):
        name = bonn(angles, ext)
        images.write_image(folder / name, px, colorspace, dtype)
        entry = {"file": name, **dict(zip(_KEYS, angles, strict=True))}
        entry.update((extra or [{}] * len(pixels))[i])
        entries.append(entry)
    if not manifest:
        return folder
    doc = {"schema": "hdt.capture/1", "colorspace": colorspace, "images": entries, **top}
    path = folder / "capture.json"
    path.write_text(json.dumps(doc, indent=1))
    return path


_KEYS = ("theta_view", "phi_view", "theta_light", "phi_light")


def nothing_written(out: Path) -> bool:
    """True when neither the store nor any hidden temporary of it (``.NAME.tmp-*``) exists."""
    return not [p for p in out.parent.iterdir() if out.name in p.name]
