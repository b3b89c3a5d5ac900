"""The error budget of ``hdt analyze --max-error E``: the smallest kept set found whose
dropped conditions are rebuilt within E, measured, not estimated.

The measure
-----------
Every dropped condition is rebuilt from the *final kept set* as
:mod:`.reconstruction` rebuilds it (the analysis's polar-plane neighbour blend,
:mod:`.interpolation`, neighbours restricted to kept conditions). The error is
the **relative RMSE over the dropped conditions**,
``sqrt(sum (x - x_hat)^2 / sum x^2)`` with both sums over every texel and channel
of every dropped condition, at the store's full resolution. (The renderer's
``barycentric`` and ``cubic`` need every view-light pair and cannot run on a
subset; the render reads the full store anyway.)

The search
----------
1. The shortest prefix of the method's ranking whose error is at most E, by
   bisection on its length, each step a streaming pass at the ranking resolution;
2. verification at full resolution; while the error exceeds E the set grows by
   the dropped conditions rebuilt worst (a tenth of the dropped, at least one),
   each a pass. It ends: keeping everything drops nothing (error 0).

The achieved figure (and the worst single dropped condition's relative RMSE)
goes to the analysis attributes and the summary.
"""

from __future__ import annotations

import math

import numpy as np

from ..progress import ProgressFn
from ..store import Store
from .interpolation import Neighbourhood
from .streaming import stream_residuals

MEASURE = (
    "relative RMSE of the dropped conditions rebuilt from the kept ones "
    "(sqrt(sum d^2 / sum x^2) over their texels and channels, full resolution)"
)


def dropped_error(
    store: Store, alive: np.ndarray, nb: Neighbourhood, factor: int = 1
) -> tuple[float, np.ndarray]:
    """Relative RMSE of the dropped (not ``alive``) conditions and each one's own (n,).

    Kept conditions have relative RMSE 0 in the array; no dropped condition: 0.0.
    """
    dropped = np.flatnonzero(~alive)
    if dropped.size == 0:
        return 0.0, np.zeros(store.n)
    res = stream_residuals(store, nb.supports(alive, dropped), factor)
    energy = float(res.energies[dropped].sum())
    total = float(np.sqrt(res.sq[dropped].sum() / energy)) if energy > 0 else 0.0
    own = np.zeros(store.n)
    e = res.energies[dropped]
    own[dropped] = np.sqrt(res.sq[dropped] / np.where(e > 0, e, 1.0))
    return total, own


def select_within(
    store: Store,
    order: np.ndarray,
    budget: float,
    nb: Neighbourhood,
    factor: int,
    progress: ProgressFn | None = None,
) -> tuple[np.ndarray, dict]:
    """The kept set of the budget: (k,) int64 ascending, and what it achieves.

    Parameters
    ----------
    order : (n,) the ranking, most important first
    budget : the largest relative RMSE of the dropped conditions
    nb : the grid's neighbourhood
    factor : the ranking resolution's box-filter factor (for the bisection)

    Returns
    -------
    kept, info : ``info`` has ``measure``, ``rel_rmse`` (achieved, full resolution),
        ``worst_condition`` (the largest relative RMSE of one dropped condition),
        ``bisection_passes``, ``grown`` (conditions added by the verification)
    """
    n = store.n

    def alive_of(count: int) -> np.ndarray:
        alive = np.zeros(n, bool)
        alive[order[:count]] = True
        return alive

    lo, hi, passes = 1, n, 0
    while lo < hi:
        mid = (lo + hi) // 2
        err, _ = dropped_error(store, alive_of(mid), nb, factor)
        passes += 1
        if progress is not None:
            progress(passes, math.ceil(math.log2(max(n, 2))), "error budget")
        if err <= budget:
            hi = mid
        else:
            lo = mid + 1
    alive = alive_of(lo)
    grown = 0
    while True:
        err, own = dropped_error(store, alive, nb, 1)
        if err <= budget:
            break
        dropped = np.flatnonzero(~alive)
        step = max(1, dropped.size // 10)
        worst = dropped[np.argsort(-own[dropped], kind="stable")[:step]]
        alive[worst] = True
        grown += worst.size
    info = {
        "measure": MEASURE,
        "budget": float(budget),
        "rel_rmse": err,
        "worst_condition": float(own.max()),
        "bisection_passes": passes,
        "grown": grown,
    }
    return np.flatnonzero(alive).astype(np.int64), info
