"""``synthesize``: a store's analysis features in, a ``synthesis/NAME`` group out.

The group holds one array, ``source_map`` (Ho, Wo, 2) int32 of (row, col) into
the exemplar (see :mod:`hdt_pipeline.tiles`), and attributes validated by
``schemas/synthesis.schema.json``: the parameters as run (the method's automatic
choices filled in; the provenance keeps them as asked), the quality metrics
(sampled or full, :mod:`.metrics`) and the provenance (hash of the analysis it
was matched on); wall-clock timings go to the summary only, so the store stays
byte-reproducible.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..hashing import hash_json
from ..params import as_dict
from ..progress import ProgressFn
from ..schemas import validate
from ..store import groups, open_store, write_group
from .features import load_features, normalise
from .metrics import score
from .metrics_blocks import score_blocks
from .params import SynthesisParams
from .registry import SYNTHESIS_METHODS

SCHEMA = "hdt.synthesis/1"
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def run_method(
    features: np.ndarray, params: SynthesisParams, progress: ProgressFn | None = None
) -> tuple[np.ndarray, SynthesisParams]:
    """Run the method ``params.method`` on raw analysis features.

    Parameters
    ----------
    features : (H, W, K) float, as written by ``hdt analyze``
    params : validated parameters

    Returns
    -------
    source_map : (params.height, params.width, 2) int32, every entry inside the exemplar
    as_run : the parameters with the method's automatic choices filled in (the
        ``reuse`` and ``jitter`` of :mod:`.remedy`); running with them gives the same map
    """
    feats = normalise(features, params.max_features)
    return SYNTHESIS_METHODS.spec(params.method).run(feats, params, progress)


def synthesize_map(
    features: np.ndarray, params: SynthesisParams, progress: ProgressFn | None = None
) -> np.ndarray:
    """:func:`run_method`'s source map alone: (params.height, params.width, 2) int32."""
    return run_method(features, params, progress)[0]


def synthesize(
    store_path: str | Path,
    params: SynthesisParams,
    name: str | None = None,
    progress: ProgressFn | None = None,
) -> dict:
    """Synthesize a tile of a store's BTF and write it as ``synthesis/NAME``.

    Parameters
    ----------
    store_path : the .hdt store; it must hold an ``analysis`` group
    params : size, method, seed, tileable, ...
    name : group name (default: the method's name); letters, digits, ``_.-``

    Returns
    -------
    dict (JSON-ready): store, name, method, size, tileable, metrics, timings.

    Raises
    ------
    StoreError : no store, or no analysis (run ``hdt analyze`` first).
    ParameterError : a bad name, or a patch that does not fit the exemplar.
    """
    name = params.method if name is None else name
    if not NAME_PATTERN.match(name):
        raise ParameterError(
            "name", f"expected letters, digits, '_', '.' or '-' (at most 64), got {name!r}"
        )
    store = open_store(store_path)
    features, analysis_hash = load_features(store.path, store.shape[:2])
    t0 = time.perf_counter()
    smap, as_run = run_method(features, params, progress)
    t1 = time.perf_counter()
    if params.metrics == "sample":
        metrics = score(store, smap, params.tileable, params.metric_conditions, sample=True)
    else:
        metrics = score_blocks(store.path, smap, params.tileable, params.metric_conditions)
    t2 = time.perf_counter()
    asked = as_dict(params)
    attrs = {
        "schema": SCHEMA,
        "params": as_dict(as_run),
        "exemplar": {"height": store.shape[0], "width": store.shape[1]},
        "metrics": metrics,
        "provenance": {
            "stage": "synthesize",
            "params": asked,
            "inputs": {
                "analysis": analysis_hash,
                "texels": hash_json(store.attrs.get("checksums", {})),
            },
        },
    }
    group = groups.synthesis(name)
    validate(attrs, "synthesis", store.path / group)
    write_group(store.path, group, {groups.SOURCE_MAP: smap}, attrs)
    return {
        "store": str(store.path),
        "name": name,
        "group": group,
        "method": params.method,
        "size": [params.width, params.height],
        "tileable": params.tileable,
        "metrics": metrics,
        "timings": {"synthesis_s": t1 - t0, "metrics_s": t2 - t1},
    }
