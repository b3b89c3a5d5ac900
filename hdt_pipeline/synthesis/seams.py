"""Where a source map jumps: the texels near its seams (the hybrid's re-synthesis, the polish)."""

from __future__ import annotations

import numpy as np

from .metrics import edge_continuity


def near_seams(smap: np.ndarray, radius: int, wrap: bool) -> np.ndarray:
    """Texels within ``radius`` (square neighbourhood) of a jump of the source map.

    A texel is at a jump when its right or lower neighbour (across the wrap when
    ``wrap``) is not its exemplar neighbour; both texels of the edge count.

    Returns
    -------
    (Ho, Wo) bool.
    """
    cont, valid = edge_continuity(smap, wrap)
    edge = valid & ~cont
    jump = edge[0] | np.roll(edge[0], 1, axis=1) | edge[1] | np.roll(edge[1], 1, axis=0)
    return grown(jump, radius, wrap)


def grown(mask: np.ndarray, radius: int, wrap: bool) -> np.ndarray:
    """(Ho, Wo) bool: the texels within ``radius`` (square neighbourhood) of one of ``mask``,
    across the tile's edges when ``wrap``.

    The same as ``scipy.ndimage.maximum_filter(mask, 2 radius + 1, mode="wrap" or
    "constant")``, which is 6-10x slower on these bool masks (512 x 512 at radius 3,
    4096 x 4096 at radius 6) and would add its 45 ms import to the command.
    """
    pad = np.pad(mask, radius, mode="wrap" if wrap else "constant")
    ho, wo = mask.shape
    side = 2 * radius + 1
    across = np.zeros((pad.shape[0], wo), bool)  # any texel of the mask in each row's window
    for d in range(side):
        across |= pad[:, d : d + wo]
    out = np.zeros((ho, wo), bool)
    for d in range(side):
        out |= across[d : d + ho]
    return out
