"""Numba kernel of the seam closing that ends the polish (:func:`~.polish.polish`).

The polish chooses texels by how well their windows match the exemplar, and
leaves discontinuities of the source map that a neighbour's continuation would
close. :func:`close_seams` is one sweep of iterated conditional modes on a
Markov random field over the map: the pairwise term is the seam cost of metric
(b) (:func:`~._kernels.seam_costs`, here on the features), the unary term
``anchor`` times the squared feature distance of a texel's source from the one
the polish chose for it (which holds what its windows want). Each texel at a
jump takes, of its own source and the four continuations of its neighbours
(the exemplar texel that would make that edge continuous), the one of least
energy over its four edges.

The sweep is red-black: the texels with ``y + x`` even choose first, all at
once, then the odd ones. Two texels of one colour share no edge, so each
choice reads only texels that do not move meanwhile: the rows run in parallel
with byte-identical results at any thread count, and the energy of the map
never rises. On a torus of odd side the last row (column) meets the
first one in its own colour; those texels choose last, one after another.
"""

from __future__ import annotations

from ..jit import njit, prange
from ._kernels import _edge_cost
from ._optimize_kernels import _STEP_X, _STEP_Y, _out_index


@njit(cache=True)
def _texel_cost(vals, smap, y, x, wrap):
    """Summed cost of the edges of output texel (y, x) to its 4 neighbours (those that exist)."""
    ho, wo = smap.shape[0], smap.shape[1]
    total = _edge_cost(vals, smap, y, x, 0, wrap)[0] + _edge_cost(vals, smap, y, x, 1, wrap)[0]
    if x > 0 or wrap:
        total += _edge_cost(vals, smap, y, (x - 1) % wo, 0, wrap)[0]
    if y > 0 or wrap:
        total += _edge_cost(vals, smap, (y - 1) % ho, x, 1, wrap)[0]
    return total


@njit(cache=True)
def _choose(vals, smap, y, x, wrap, anchor):
    """Output texel (y, x) takes the least-energy of its source and its neighbours'
    continuations (in place; the first of equal energies, its own source first, wins)."""
    best = _texel_cost(vals, smap, y, x, wrap)
    if best == 0.0:
        return
    ho, wo = smap.shape[0], smap.shape[1]
    h, w = vals.shape[0], vals.shape[1]
    oy, ox = smap[y, x, 0], smap[y, x, 1]
    by, bx = oy, ox
    for k in range(4):
        qy = _out_index(y + _STEP_Y[k], ho, wrap)
        qx = _out_index(x + _STEP_X[k], wo, wrap)
        if qy < 0 or qx < 0:
            continue
        cy = smap[qy, qx, 0] - _STEP_Y[k]
        cx = smap[qy, qx, 1] - _STEP_X[k]
        if cy < 0 or cy >= h or cx < 0 or cx >= w:
            continue
        smap[y, x, 0] = cy
        smap[y, x, 1] = cx
        cost = _texel_cost(vals, smap, y, x, wrap)
        for c in range(vals.shape[2]):
            d = vals[cy, cx, c] - vals[oy, ox, c]
            cost += anchor * d * d
        if cost < best:
            best, by, bx = cost, cy, cx
    smap[y, x, 0] = by
    smap[y, x, 1] = bx


@njit(cache=True, parallel=True)
def close_seams(vals, smap, wrap, anchor):
    """One red-black sweep of the seam closing of the module docstring.

    Parameters
    ----------
    vals : (H, W, D) float32, exemplar features
    smap : (Ho, Wo, 2) int32 source map, every entry inside the exemplar
    wrap : bool, toroidal output (the wrap-around edges count)
    anchor : float >= 0, the weight of a texel's distance from its source in ``smap``

    Returns
    -------
    (Ho, Wo, 2) int32, a new source map whose energy is at most ``smap``'s (with
    ``anchor = 0``, its summed seam cost).
    """
    ho, wo = smap.shape[0], smap.shape[1]
    out = smap.copy()
    last_y = 1 if wrap and ho % 2 == 1 else 0  # an odd torus's last row and column
    last_x = 1 if wrap and wo % 2 == 1 else 0
    for colour in range(2):
        for y in prange(ho - last_y):
            for x in range((y + colour) % 2, wo - last_x, 2):
                _choose(vals, out, y, x, wrap, anchor)
    if last_y:
        for x in range(wo):
            _choose(vals, out, ho - 1, x, wrap, anchor)
    if last_x:
        for y in range(ho - last_y):
            _choose(vals, out, y, wo - 1, wrap, anchor)
    return out
