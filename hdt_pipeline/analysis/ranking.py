"""Ranking the conditions by importance: the ranking methods and the kept subset.

``adaptive``  the paper: each condition's error is the mean absolute difference
              between it and its interpolation from all its neighbours
              (:mod:`.interpolation`); rank by that error, largest first.
``greedy``    ours: repeatedly drop the condition that the *remaining* ones
              reproduce best, then re-interpolate only the conditions whose
              neighbours it was; the ranking is the reverse of the drop order.
              Unlike
              ``adaptive`` it sees that dropping two neighbours at once loses
              both, so what it keeps stays spread where it is needed.
``uniform``   the baseline: farthest-point order in the product metric of the
              two polar planes, starting at the condition nearest to
              (view, light) = (normal, normal); no texels are looked at.

Every method returns a :class:`Ranking`; :func:`select` turns it into the kept
subset for ``keep`` N (``max_error`` E: :mod:`.budget`). With a count, the stage then refines
the kept set of the methods that can (adaptive and greedy) by exchanges
(:mod:`.refine`).

:data:`~.registry.ANALYSIS_METHODS` registers them once, with their capabilities.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..halfbits import kernel_view
from . import _kernels
from .interpolation import Neighbourhood


@dataclasses.dataclass(frozen=True)
class Ranking:
    """Conditions ordered by importance.

    Attributes
    ----------
    order : (n,) int64, condition indices, most important first
    score : (n,) float64 or None. The error each condition was judged by, such
        that walking ``order`` backwards drops conditions in turn: adaptive, its
        interpolation error; greedy, its error when it was dropped (inf for the
        survivor); None for uniform (no error budget possible).
    """

    order: np.ndarray
    score: np.ndarray | None


@dataclasses.dataclass(frozen=True)
class MethodInput:
    """What a ranking method may use.

    Attributes
    ----------
    error : (n,) float64, each condition's error from all its neighbours
    neighbourhood : :class:`Neighbourhood` of the grid
    texels : (n, T) float32 or float16 at the ranking resolution, or None if the
        method does not need them (capability ``"texels"``)
    """

    error: np.ndarray
    neighbourhood: Neighbourhood
    texels: np.ndarray | None


def rank_adaptive(inp: MethodInput) -> Ranking:
    """The paper's ranking: error from all neighbours, largest first (ties: lower index)."""
    order = np.lexsort((np.arange(inp.error.size), -inp.error))
    return Ranking(order.astype(np.int64), inp.error.astype(np.float64))


def rank_greedy(inp: MethodInput) -> Ranking:
    """Drop the best-reproduced remaining condition until one is left; reverse the order."""
    if inp.texels is None:
        raise ValueError("greedy ranking needs the texels")
    drop, drop_error = _kernels.greedy_order(
        kernel_view(inp.texels), inp.error.astype(np.float64), *inp.neighbourhood.kernel_args()
    )
    return Ranking(drop[::-1].copy(), drop_error)


def rank_uniform(inp: MethodInput) -> Ranking:
    """Evenly spread conditions: farthest-point order from the (normal, normal) condition."""
    nb = inp.neighbourhood
    radius = (nb.pv**2).sum(axis=1)[nb.view_index] + (nb.pl**2).sum(axis=1)[nb.light_index]
    first = int(np.argmin(radius))
    order = _kernels.farthest_point_order(nb.view_index, nb.light_index, nb.pv, nb.pl, first)
    return Ranking(order, None)


def select(ranking: Ranking, keep: int) -> np.ndarray:
    """The first ``keep`` conditions of the order, sorted ascending: (k,) int64.

    (An error budget is not a prefix of the score: :func:`.budget.select_within`.)
    """
    return np.sort(ranking.order[: int(keep)]).astype(np.int64)
