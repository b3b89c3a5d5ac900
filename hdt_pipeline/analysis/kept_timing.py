"""Time against kept conditions (the paper's Fig. 7), measured on a store's own analysis.

A run analyses at one kept count. :func:`time_against_kept` times the same
feature step (:func:`~.analyze.feature_step`: read the conditions, texel
vectors, principal components, distance agreement: what synthesis matches
on, and what stands in for the paper's SAD table) at smaller kept counts: the
first ``k * f`` of the analysis's kept set in ranking order, for each
fraction ``f``. The kept count itself is not re-timed: the analysis stage's
own ``seconds.features`` is that point.

The timings are wall-clock seconds and live only in what the caller writes
(``report.html``); the store is not touched.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..store import groups, open_store, read_group
from .analyze import feature_step
from .params import AnalysisParams

#: fractions of the kept count timed by default (the kept count is the stage's own point):
#: together about 0.75x the stage's own feature step on the demo (BENCHMARKS.md, view), what the
#: report adds to a run
FRACTIONS = (1 / 32, 1 / 16, 1 / 8, 1 / 4)


def ranked_kept(ranking: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """The kept conditions in ranking order (most important first).

    Parameters
    ----------
    ranking : (n,) int64, every condition, most important first
    kept : (k,) int64 condition indices

    Returns
    -------
    (k,) int64, ``kept`` sorted by each condition's position in ``ranking``.
    """
    position = np.empty(ranking.size, np.int64)
    position[ranking] = np.arange(ranking.size)
    return kept[np.argsort(position[kept], kind="stable")]


def time_against_kept(store_path: str | Path, fractions=FRACTIONS) -> dict:
    """Seconds of the analysis's feature step at fractions of its kept count.

    Parameters
    ----------
    store_path : an analysed ``.hdt`` store
    fractions : each in (0, 1); counts below one condition, and repeats, are skipped

    Returns
    -------
    dict : ``conditions`` (n), ``kept`` (the analysis's kept count), ``counts``
    (int, ascending) and ``seconds`` (float, one per count), each from one
    timed run after a one-condition warm-up.

    Raises
    ------
    StoreError : not a store, or no analysis group.
    """
    store = open_store(store_path)
    arrays, attrs = read_group(store_path, groups.ANALYSIS, only=("ranking", "kept"))
    given = attrs["provenance"]["params"]
    params = AnalysisParams(features=given["features"], seed=given["seed"], pairs=given["pairs"])
    order = ranked_kept(arrays["ranking"], arrays["kept"])
    counts = sorted({int(order.size * f) for f in fractions} - {0})
    feature_step(store, np.sort(order[:1]), params)  # codecs, BLAS threads: not the curve's cost
    seconds = []
    for m in counts:
        t0 = time.perf_counter()
        feature_step(store, np.sort(order[:m]), params)
        seconds.append(time.perf_counter() - t0)
    return {"conditions": store.n, "kept": int(order.size), "counts": counts, "seconds": seconds}
