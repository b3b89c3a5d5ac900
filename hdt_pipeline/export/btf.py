"""Export a store as a factorized UBO2014 ``.btf`` (``hdt export --format btf``).

The store's texels (working colour space, cosine included) are factorized per
channel by the streaming randomized SVD and written as a DFMF file
(:func:`hdt_pipeline.formats.ubo2014_writer.write_btf`), reading a block of
conditions at a time, so memory stays bounded by the sketch (conditions x
(K + 10) and (K + 10) x texels per channel, float64) plus one block. The
file's XML names the working colour space, which ``hdt ingest`` and the
renderer read back. The Bonn readers need the conditions to be a full
view x light product; ``btf.hh`` (``btf-extractor``) also needs as many views
as lights (it takes ``rows = lights^2``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..formats.ubo2014_layout import colorspace_xml
from ..formats.ubo2014_writer import write_btf
from ..progress import ProgressFn
from ..store import open_store, read_conditions
from .params import ExportParams


def export_btf(
    store_path: str | Path,
    params: ExportParams,
    out: str | Path,
    progress: ProgressFn | None = None,
) -> dict:
    """Write every condition of a store as a DFMF ``.btf``, atomically.

    Returns
    -------
    JSON-ready summary: the writer's (path, components and relative RMSE per
    channel, bytes, ...) plus the store, the colour space and the compression
    ratio against the store's float16 texels.

    Raises
    ------
    InputError : not a ``.btf`` target, conditions not a full view x light product.
    ParameterError : ``max_error`` not reached within ``max_components``.
    """
    out = Path(out)
    if out.suffix.lower() != ".btf":
        raise InputError(str(out), "expected a .btf file for --format btf", field="out")
    store = open_store(store_path)
    colorspace = store.attrs["colorspace"]["working"]
    summary = write_btf(
        out,
        lambda start, stop: read_conditions(store, np.arange(start, stop)),
        store.conditions,
        components=params.components,
        max_error=params.max_error,
        max_components=params.max_components,
        scalar=params.scalar,
        xml=colorspace_xml(colorspace),
        progress=progress,
    )
    h, w, c = store.shape
    half_bytes = store.n * h * w * c * 2
    return {
        **summary,
        "store": str(store.path),
        "format": "btf",
        "colorspace": colorspace,
        "compression_ratio": round(half_bytes / summary["bytes"], 2),
    }
