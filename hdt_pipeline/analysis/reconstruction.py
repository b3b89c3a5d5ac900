"""How well a kept subset reproduces the whole BTF: the yardstick of the methods.

Every dropped condition is interpolated from the kept ones with the same
neighbour weights as the analysis (:mod:`.interpolation`, the neighbours
restricted to kept conditions; the nearest kept condition when none is a
neighbour); kept conditions are reproduced exactly. The figure of merit is the
relative RMSE over the full BTF:
``sqrt(sum (x - x_hat)^2 / sum x^2)`` over every texel, channel and condition.
"""

from __future__ import annotations

import numpy as np

from ..progress import ProgressFn
from ..store import Store
from .interpolation import Neighbourhood
from .streaming import stream_residuals


def reconstruction_error(
    store: Store,
    kept: np.ndarray,
    neighbourhood: Neighbourhood | None = None,
    factor: int = 1,
    progress: ProgressFn | None = None,
) -> dict[str, float]:
    """Relative RMSE of the BTF rebuilt from ``kept`` conditions.

    Parameters
    ----------
    store : the opened store
    kept : (k,) int64 condition indices
    neighbourhood : of ``store.grid`` (built if None)
    factor : box-filter factor (1 = full resolution)

    Returns
    -------
    dict : ``rel_rmse`` over the full BTF; ``rel_mae``, the mean absolute residual
    divided by the BTF's RMS value; ``fallback``, the fraction of dropped
    conditions that had no kept neighbour; ``seconds`` of the pass.
    """
    nb = neighbourhood or Neighbourhood.from_grid(store.grid)
    alive = np.zeros(store.n, bool)
    alive[np.asarray(kept, np.int64)] = True
    dropped = np.flatnonzero(~alive)
    support = nb.supports(alive, dropped)
    res = stream_residuals(store, support, factor, progress=progress)
    total = store.n * res.values
    rms = np.sqrt(res.energy / total) if res.energy > 0 else 1.0
    return {
        "rel_rmse": float(np.sqrt(res.sq.sum() / res.energy)) if res.energy > 0 else 0.0,
        "rel_mae": float(res.sad.sum() / total / rms),
        "fallback": float(support.fallback[dropped].mean()) if dropped.size else 0.0,
        "seconds": res.seconds,
    }
