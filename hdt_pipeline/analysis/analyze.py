"""The analysis stage: rank conditions by importance, keep a subset, build features.

:func:`analyze` writes the store's ``analysis`` group:

``error``       (n,) float64  each condition's interpolation error from all its
                              neighbours (:mod:`.interpolation`): the mean absolute
                              difference per texel and channel between the real
                              texture and the interpolated one (the paper's SAD
                              divided by texels x channels), at the ranking resolution
``ranking``     (n,) int64    condition indices, most important first
``kept``        (k,) int64    the kept subset, ascending
``features``    (H, W, K) float32  per-texel features over the kept conditions at
                              the store's full resolution (:mod:`.features`)
``mean``        (k*C,) float32 and ``components`` (K, k*C) float32: the projection,
                              ``features = (vector - mean) @ components.T``, vector
                              = a texel's values ordered (kept condition, channel)
``drop_error``  (n,) float64  greedy only: each condition's error when dropped
``ranked_kept`` (k,) int64    with the refinement (:mod:`.refine`; adaptive and
                              greedy, a count, ``refine`` > 0): the ranking's own
                              kept set, before the exchanges that gave ``kept``
``sad``         (H*W, H*W) float32  with ``exact_sad``: the paper's pairwise table

and ``analysis/importance.png`` (:mod:`.plot`). Attributes follow
``schemas/analysis.schema.json``; with ``max_error`` the attribute ``budget`` holds
the measured error of the kept set (:mod:`.budget`).
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .. import atomic
from ..errors import ParameterError
from ..hashing import hash_json
from ..params import as_dict
from ..progress import ProgressFn
from ..schemas import validate
from ..store import Store, groups, open_store, read_conditions, write_group
from ..tiles import texel_vectors
from . import features as feat
from .budget import select_within
from .interpolation import Neighbourhood
from .params import DEFAULT_KEEP_MAX, AnalysisParams
from .ranking import MethodInput, Ranking, select
from .refine import refine, refine_factor
from .registry import ANALYSIS_METHODS, REFINE, TEXELS
from .streaming import stream_residuals

SCHEMA = "hdt.analysis/1"
#: Largest in-memory copy of all conditions that ``greedy`` may hold (bytes).
GREEDY_MAX_BYTES = 4 * 1024**3
ERROR_UNIT = "mean absolute difference per texel and channel (SAD / (texels x channels))"


def ranking_factor(shape: tuple[int, int, int], resolution: int | None) -> int:
    """Box-filter factor for ``resolution`` on an (H, W, C) texture; ParameterError if none."""
    h, w, _ = shape
    if resolution is None or resolution == h:
        return 1
    ok = [r for r in range(1, h + 1) if h % r == 0 and w % (h // r) == 0]
    if resolution > h or h % resolution or w % (h // resolution):
        raise ParameterError(
            "resolution",
            f"expected a height that divides the {h}x{w} texture evenly "
            f"(one of {', '.join(map(str, ok))}), got {resolution}",
            value=resolution,
        )
    return h // resolution


def _resolve_keep(params: AnalysisParams, n: int) -> int | None:
    if params.max_error is not None:
        return None
    if params.keep is None:
        return min(DEFAULT_KEEP_MAX, math.ceil(n / 2))
    if params.keep > n:
        raise ParameterError(
            "keep", f"expected at most {n} (the store's conditions), got {params.keep}"
        )
    return int(params.keep)


def store_hash(store: Store) -> str:
    """The store's content hash: the hash of its root ``checksums`` attribute."""
    return hash_json(store.attrs.get("checksums", {}))


def _degrees(conditions: np.ndarray) -> list[list[float]]:
    return np.round(np.degrees(conditions), 3).tolist()


@dataclasses.dataclass(frozen=True)
class Ranked:
    """What :func:`rank_conditions` measured.

    Attributes
    ----------
    error : (n,) float64 mean absolute residual per texel and channel
    ranking : :class:`~.ranking.Ranking`
    seconds_pass, seconds_rank : wall time of the streaming pass (with the
        neighbour search) and of the ranking method after it
    coarse : (n, h, w, C) float32 texels at the refinement resolution, if asked for
    texels : (n, H, W, C) every condition's texels at the store's full resolution
        (float32, or float16 as stored), when the method collected them there
    """

    error: np.ndarray
    ranking: Ranking
    seconds_pass: float
    seconds_rank: float
    coarse: np.ndarray | None = None
    texels: np.ndarray | None = None


def rank_conditions(
    store: Store,
    method: str,
    factor: int = 1,
    progress: ProgressFn | None = None,
    coarse_factor: int | None = None,
    meanwhile: Callable[[], object] | None = None,
) -> Ranked:
    """Every condition's interpolation error and the method's ranking, in one streaming pass.

    Parameters
    ----------
    store : the opened store
    method : a name of :data:`~.registry.ANALYSIS_METHODS`
    factor : box-filter factor of the ranking resolution (:func:`ranking_factor`)
    coarse_factor : also collect the texels box-filtered by this factor
        (:func:`~.refine.refine_factor`) for the refinement
    meanwhile : called after the streaming pass, before the ranking method (whose
        kernels release the GIL): where to start work for another thread
    """
    t0 = time.perf_counter()
    spec = ANALYSIS_METHODS.spec(method)
    nb = Neighbourhood.from_grid(store.grid)
    support = nb.supports(np.ones(store.n, bool))
    res = stream_residuals(
        store,
        support,
        factor,
        collect=spec.can(TEXELS),
        coarse_factor=coarse_factor,
        progress=progress,
    )
    error = res.sad / res.values
    if meanwhile is not None:
        meanwhile()
    t1 = time.perf_counter()
    texels = None if res.texels is None else res.texels.reshape(store.n, -1)
    ranking = spec.run(MethodInput(error, nb, texels))
    full = res.texels if factor == 1 else None
    return Ranked(error, ranking, t1 - t0, time.perf_counter() - t1, res.coarse, full)


def feature_step(
    store: Store, kept: np.ndarray, params: AnalysisParams, texels: np.ndarray | None = None
) -> tuple[np.ndarray, feat.Projection, dict[str, float]]:
    """The features synthesis matches on, over the conditions ``kept``: the step
    ``seconds.features`` of :func:`analyze` times (and
    :func:`~.kept_timing.time_against_kept` times at other kept counts).

    Parameters
    ----------
    store : the opened store
    kept : (k,) int64 condition indices, ascending
    params : uses ``features``, ``seed`` and ``pairs``
    texels : (n, H, W, C) every condition's texels as read from ``store``
        (:attr:`Ranked.texels`), or None: the kept ones are read from the store
        (the same values either way)

    Returns
    -------
    vectors : (H*W, k*C) float32 texel vectors (:func:`~hdt_pipeline.tiles.texel_vectors`)
    proj : :class:`~.features.Projection` on ``params.features`` components
    agreement : :func:`~.features.distance_agreement` of the projection
    """
    chosen = read_conditions(store, kept) if texels is None else texels[kept].astype(np.float32)
    vectors = texel_vectors(chosen)
    proj = feat.principal_components(vectors, params.features, params.seed)
    agreement = feat.distance_agreement(vectors, proj.features, params.pairs, params.seed)
    return vectors, proj, agreement


#: The module that draws ``importance.png`` (matplotlib): imported by the drawing thread.
PLOT_MODULE = f"{__package__}.plot"


def _picture(grid, error: np.ndarray, kept: np.ndarray, title: str) -> bytes:
    """The importance picture's PNG bytes (:func:`.plot.importance_png`)."""
    return importlib.import_module(PLOT_MODULE).importance_png(grid, error, kept, title)


def analyze(
    store_path: str | Path, params: AnalysisParams, progress: ProgressFn | None = None
) -> dict:
    """Rank the store's conditions, keep a subset, build features; write ``analysis``.

    Parameters
    ----------
    store_path : an ``.hdt`` store
    params : :class:`AnalysisParams`
    progress : called as ``progress(done, total, message)``

    Returns
    -------
    dict, JSON-ready summary: counts, timings (s), explained variance, agreement.

    Raises
    ------
    StoreError : not a store; ParameterError : parameters that do not fit this store.
    Nothing is written unless the whole analysis succeeds.
    """
    t_start = time.perf_counter()
    store = open_store(store_path)
    n = store.n
    h, w, c = store.shape
    keep = _resolve_keep(params, n)
    factor = ranking_factor(store.shape, params.resolution)
    spec = ANALYSIS_METHODS.spec(params.method)
    if spec.can(TEXELS) and n * (h // factor) * (w // factor) * c * 4 > GREEDY_MAX_BYTES:
        raise ParameterError(
            "resolution",
            f"{params.method} holds every condition in memory: {n} x {h // factor}x{w // factor} "
            f"exceeds {GREEDY_MAX_BYTES / 1024**3:.0f} GiB; rank at a lower resolution",
        )
    if params.exact_sad and h * w > feat.EXACT_SAD_MAX_TEXELS:
        raise ParameterError(
            "exact_sad",
            f"the exact table is (H*W)^2; only for exemplars up to "
            f"{feat.EXACT_SAD_MAX_TEXELS} texels (64x64), this one is {h}x{w}",
        )

    grid = store.grid
    refining = spec.can(REFINE) and params.refine > 0 and keep is not None
    coarse_factor = refine_factor(store.shape, factor) if refining else None
    # one thread for the picture: it imports matplotlib while the ranking method runs
    # (its kernels release the GIL), and draws while numpy and BLAS compute the features
    drawing = ThreadPoolExecutor(max_workers=1)
    ranked = rank_conditions(
        store,
        params.method,
        factor,
        progress,
        coarse_factor,
        meanwhile=lambda: drawing.submit(importlib.import_module, PLOT_MODULE),
    )
    error, ranking = ranked.error, ranked.ranking
    ranked_pass, ranked_rank = ranked.seconds_pass, ranked.seconds_rank
    nb = Neighbourhood.from_grid(grid)
    budget = None
    if params.max_error is not None:
        ranked_kept, budget = select_within(
            store, ranking.order, params.max_error, nb, factor, progress
        )
    else:
        ranked_kept = select(ranking, keep)
    refined = None
    kept = ranked_kept
    if refining and ranked.coarse is not None:
        refined = refine(ranked_kept, ranked.coarse, nb, params.refine)
        kept = refined.kept
    full = ranked.texels
    del ranked

    title = f"{Path(store_path).name}: {params.method}"
    picture = drawing.submit(_picture, grid, error, kept, title)
    drawing.shutdown(wait=False)
    t0 = time.perf_counter()
    vectors, proj, agreement = feature_step(store, kept, params, full)
    del full
    t_feat = time.perf_counter() - t0
    k_eff = proj.components.shape[0]

    arrays = {
        "error": error,
        "ranking": ranking.order.astype(np.int64),
        "kept": kept,
        groups.FEATURES: proj.features.reshape(h, w, k_eff),
        "mean": proj.mean,
        "components": proj.components,
    }
    if params.method == "greedy":
        arrays["drop_error"] = ranking.score
    if refined is not None:
        arrays["ranked_kept"] = ranked_kept
    t_sad = None
    sad_agree = None
    if params.exact_sad:
        t0 = time.perf_counter()
        arrays["sad"] = feat.exact_sad(vectors)
        t_sad = time.perf_counter() - t0
        sad_agree = feat.sad_agreement(arrays["sad"], proj.features, params.pairs, params.seed)
    del vectors

    attrs = {
        "schema": SCHEMA,
        "method": params.method,
        "keep": int(kept.size),
        "kept": kept.tolist(),
        "max_error": params.max_error,
        "budget": budget,
        "resolution": h // factor,
        "error_unit": ERROR_UNIT,
        "features": k_eff,
        "projection": proj.method,
        "explained_variance": proj.explained_variance.tolist(),
        "explained_variance_total": proj.total_variance,
        "explained_ratio": proj.explained_ratio,
        "feature_agreement": agreement,
        "refine": refined.summary() if refined is not None else None,
        "provenance": {
            "stage": "analyze",
            "params": as_dict(params),
            "inputs": {"store": store_hash(store)},
        },
    }
    if sad_agree is not None:
        attrs["sad_agreement"] = sad_agree
    validate(attrs, "analysis", Path(store_path) / groups.ANALYSIS)
    t0 = time.perf_counter()
    png = picture.result()
    group = write_group(store_path, groups.ANALYSIS, arrays, attrs)
    atomic.write_bytes(group / groups.IMPORTANCE_PICTURE, png)
    t_write = time.perf_counter() - t0

    top = ranking.order[: min(5, n)]
    return {
        "store": str(store_path),
        "method": params.method,
        "conditions": n,
        "kept": int(kept.size),
        "budget": budget,
        "resolution": h // factor,
        "features": k_eff,
        "projection": proj.method,
        "explained_ratio": round(proj.explained_ratio, 6),
        "explained_variance": [round(v, 8) for v in proj.explained_variance.tolist()],
        "error": {
            "unit": ERROR_UNIT,
            "min": float(error.min()),
            "median": float(np.median(error)),
            "max": float(error.max()),
        },
        "most_important_deg": _degrees(grid.conditions[top]),
        "feature_agreement": agreement,
        **({"sad_agreement": sad_agree} if sad_agree is not None else {}),
        "refine": refined.summary() if refined is not None else None,
        "seconds": {
            "errors_pass": round(ranked_pass, 3),
            "ranking": round(ranked_rank, 3),
            **({"refine": round(refined.seconds, 3)} if refined is not None else {}),
            "features": round(t_feat, 3),
            **({"exact_sad": round(t_sad, 3)} if t_sad is not None else {}),
            "write": round(t_write, 3),
            "total": round(time.perf_counter() - t_start, 3),
        },
        "picture": str(group / groups.IMPORTANCE_PICTURE),
    }
