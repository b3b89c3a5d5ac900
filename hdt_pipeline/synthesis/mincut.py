"""Minimum-error boundary cut (Efros & Freeman 2001) by dynamic programming.

Where a new patch overlaps texels already placed, the boundary between old and
new runs along the path of least squared difference through each overlap
strip, so the two patches meet where they agree most.
"""

from __future__ import annotations

import numpy as np

from ._kernels import min_error_path

#: Sides of a patch window in the order :func:`cut_mask` takes their widths.
SIDES = ("top", "left", "bottom", "right")


def strip_keep_old(err: np.ndarray) -> np.ndarray:
    """Cut one vertical overlap strip whose old side is column 0.

    Parameters
    ----------
    err : (R, w) float, per-texel error between old and new in the strip

    Returns
    -------
    (R, w) bool : True left of the minimum-error path (the old patch stays),
    False on and right of it (the new patch is used).
    """
    path = min_error_path(np.ascontiguousarray(err, dtype=np.float64))
    return np.arange(err.shape[1])[None, :] < path[:, None]


def cut_mask(err: np.ndarray, widths: tuple[int, int, int, int]) -> np.ndarray:
    """Which texels of a patch window take the new patch.

    Parameters
    ----------
    err : (P, P) float, per-texel error between the old and the new patch
    widths : overlap width on each side, in :data:`SIDES` order (0 = no overlap
        there). Each side is cut independently; a texel takes the new patch
        only if it lies on the new side of every cut.

    Returns
    -------
    (P, P) bool, True where the new patch is written.
    """
    p = err.shape[0]
    new = np.ones((p, p), dtype=bool)
    top, left, bottom, right = widths
    if left:
        new[:, :left] &= ~strip_keep_old(err[:, :left])
    if right:
        new[:, p - right :] &= ~strip_keep_old(err[:, p - right :][:, ::-1])[:, ::-1]
    if top:
        new[:top, :] &= ~strip_keep_old(err[:top, :].T).T
    if bottom:
        new[p - bottom :, :] &= ~strip_keep_old(err[p - bottom :, :][::-1].T).T[::-1]
    return new
