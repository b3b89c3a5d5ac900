"""Numeric kernel of the peer benchmark: a copied tile's source map read back from its pixels."""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def window_agreement(
    ex_codes: np.ndarray,
    tile_codes: np.ndarray,
    y: int,
    x: int,
    cy: int,
    cx: int,
    radius: int,
) -> int:
    """How many texels of the tile's window around (y, x) have the colour the exemplar has
    at the same offset from (cy, cx) (both inside their images); int."""
    h, w = ex_codes.shape
    ho, wo = tile_codes.shape
    agree = 0
    for dy in range(-radius, radius + 1):
        ty, ey = y + dy, cy + dy
        if ty < 0 or ty >= ho or ey < 0 or ey >= h:
            continue
        for dx in range(-radius, radius + 1):
            tx, ex = x + dx, cx + dx
            if 0 <= tx < wo and 0 <= ex < w and ex_codes[ey, ex] == tile_codes[ty, tx]:
                agree += 1
    return agree


@nb.njit(cache=True)
def recover_sources(
    ex_codes: np.ndarray,
    tile_codes: np.ndarray,
    by_code: np.ndarray,
    first: np.ndarray,
    count: np.ndarray,
    radius: int,
) -> np.ndarray:
    """The source of every tile texel, in raster order.

    Parameters
    ----------
    ex_codes : (H, W) int64 colour code of each exemplar texel
    tile_codes : (Ho, Wo) int64 colour code of each tile texel
    by_code : (H * W,) int64 flat exemplar indices sorted by colour code (stable)
    first, count : (Ho, Wo) int64, where each tile texel's colour starts in ``by_code``
        and how many exemplar texels have it (0: none)
    radius : the windows compared are (2 radius + 1)^2

    Returns
    -------
    (Ho, Wo, 2) int32 (row, col): of the exemplar texels of the tile texel's colour, the
    one whose window agrees with the tile's on the most texels
    (:func:`window_agreement`). The continuations of the left and upper neighbours'
    sources are tried first and every exemplar texel of the colour after them, so ties
    go to a continuation (a flat region keeps one run), then to the first in raster
    order. (0, 0) where the colour is not in the exemplar.
    """
    h, w = ex_codes.shape
    ho, wo = tile_codes.shape
    smap = np.zeros((ho, wo, 2), np.int32)
    for y in range(ho):
        for x in range(wo):
            code = tile_codes[y, x]
            best, best_y, best_x = -1, 0, 0
            for j in range(-2, count[y, x]):
                if j == -2:
                    if x == 0:
                        continue
                    cy, cx = smap[y, x - 1, 0], smap[y, x - 1, 1] + 1
                elif j == -1:
                    if y == 0:
                        continue
                    cy, cx = smap[y - 1, x, 0] + 1, smap[y - 1, x, 1]
                else:
                    flat = by_code[first[y, x] + j]
                    cy, cx = flat // w, flat % w
                if cy >= h or cx >= w or ex_codes[cy, cx] != code:
                    continue
                agree = window_agreement(ex_codes, tile_codes, y, x, cy, cx, radius)
                if agree > best:
                    best, best_y, best_x = agree, cy, cx
            smap[y, x, 0] = best_y
            smap[y, x, 1] = best_x
    return smap
