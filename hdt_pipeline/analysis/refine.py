"""Refining a kept subset by exchanges: the set the ranking chose, made to reproduce the BTF.

A ranking decides which conditions matter; taking the top N of it still
decides them one at a time. The paper's adaptive ranking judges every
condition against *all* its neighbours, so its top N crowds onto the edge ring
of the grid (theta = 70 deg has no neighbour beyond it), and whole regions of
the hemisphere end up with no kept condition at all. The refinement keeps the
count and moves conditions: it drops a kept condition, takes in one of the
dropped conditions the kept set now reproduces worst, and keeps the swap only
when the total squared residual of all dropped conditions (each interpolated
from its kept neighbours, :mod:`.interpolation`) goes down
(:func:`._exchange.exchange`).

It runs on every condition's texture box-filtered to at most
:data:`REFINE_SIDE` texels high, collected during the ranking's streaming pass
(:func:`refine_factor`): the kept set is about where on the hemispheres the BTF
changes, which low-pass texels show as well as full ones, at a sixty-fourth of
the cost at 128 px.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from . import _exchange
from .interpolation import Neighbourhood

#: Height (texels) the refinement's textures are box-filtered down to, at most.
REFINE_SIDE = 16
#: Worst-reproduced dropped conditions tried as the replacement of each kept one.
CANDIDATES = 4


@dataclasses.dataclass(frozen=True)
class Refinement:
    """What the refinement did.

    Attributes
    ----------
    kept : (k,) int64, the refined kept set, ascending
    totals : (sweeps + 1,) float64, total squared residual of the dropped
        conditions (at the refinement resolution) before and after each sweep
    swaps : int, exchanges taken
    seconds : float, wall time
    """

    kept: np.ndarray
    totals: np.ndarray
    swaps: int
    seconds: float

    def summary(self) -> dict:
        """JSON-ready, no timing (it goes into the store): sweeps, swaps, totals."""
        first, last = float(self.totals[0]), float(self.totals[-1])
        return {
            "sweeps": int(self.totals.size - 1),
            "swaps": int(self.swaps),
            "residual_before": first,
            "residual_after": last,
            "residual_ratio": last / first if first > 0 else 1.0,
        }


def refine_factor(shape: tuple[int, int, int], factor: int) -> int:
    """Box-filter factor of the refinement textures for an (H, W, C) store.

    The smallest multiple ``m * factor`` of the ranking factor that divides H
    and W with ``H / (m * factor) <= REFINE_SIDE``; the largest such multiple
    when none gets that low (a store whose sides have few divisors).
    """
    h, w = shape[0] // factor, shape[1] // factor
    common = [m for m in range(1, h + 1) if h % m == 0 and w % m == 0]
    small = [m for m in common if h // m <= REFINE_SIDE]
    return factor * (small[0] if small else common[-1])


def refine(
    kept: np.ndarray, texels: np.ndarray, neighbourhood: Neighbourhood, sweeps: int
) -> Refinement:
    """Exchange kept conditions for dropped ones while the dropped ones get better reproduced.

    Parameters
    ----------
    kept : (k,) int64, the kept set a ranking chose, 1 <= k <= n
    texels : (n, h, w, C) float32, every condition at the refinement resolution
    neighbourhood : :class:`Neighbourhood` of the store's grid
    sweeps : int >= 0, passes over the kept set (0: returned unchanged)

    Returns
    -------
    :class:`Refinement`
    """
    t0 = time.perf_counter()
    kept = np.ascontiguousarray(np.sort(kept), dtype=np.int64)
    n = texels.shape[0]
    if sweeps == 0 or kept.size in (0, n):
        return Refinement(kept, np.zeros(1), 0, time.perf_counter() - t0)
    flat = np.ascontiguousarray(texels.reshape(n, -1), dtype=np.float32)
    out, totals, swaps = _exchange.exchange(
        flat, kept, int(sweeps), CANDIDATES, *neighbourhood.kernel_args()
    )
    return Refinement(out, totals, int(swaps), time.perf_counter() - t0)
