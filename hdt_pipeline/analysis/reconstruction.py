"""How well a kept subset reproduces the whole BTF: the yardstick of the methods.

Every dropped condition is interpolated from the kept ones with the same
neighbour weights as the analysis (:mod:`.interpolation`, the neighbours
restricted to kept conditions; the nearest kept condition when none is a
neighbour); kept conditions are reproduced exactly. The figure of merit is the
relative RMSE over the full BTF:
``sqrt(sum (x - x_hat)^2 / sum x^2)`` over every texel, channel and condition.

The blend is convex in the BRDF domain (each tap divided by its light cosine),
so a Lambertian BTF is rebuilt exactly from any kept set; it is no bound on the
error of a glossy one. A ranking keeps the conditions that interpolate worst,
on a glossy material the specular peaks, and with few kept the peaks are the
only taps of many dim conditions. On the procedural leather (medium grid, 32 px,
16 to 128 of 3025 conditions kept by the greedy ranking) the kept conditions are
2.6 to 5 times their view's median brightness, a quarter to over half of the
dropped ones are rebuilt from taps all over 3 times brighter than themselves,
and the relative RMSE is 1.5 to 5, worse than predicting zero (0.6 to 0.94);
the cosine gain (up to 3.9 on that grid) accounts for a factor of about 1.4,
and the adaptive and uniform rankings' kept sets fare no better.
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
