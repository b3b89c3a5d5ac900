"""Export a store as a factorized UBO2014 ``.btf`` (``hdt export --format btf``).

The store's texels (working colour space, cosine included) are factorized by
the streaming randomized SVD (per channel, DFMF; or all channels in one, FMF1,
optionally of log values: the dynamic-range reduction) and written as a ``.btf`` file
(:func:`hdt_pipeline.formats.ubo2014_writer.write_btf`), reading a block of
conditions at a time, so memory stays bounded by the sketch (conditions x
(K + 10) and (K + 10) x texels per channel, float64) plus one block. The
file's XML names the working colour space, which ``hdt ingest`` and the
renderer read back. The Bonn readers need the conditions to be a full
view x light product; ``btf.hh`` (``btf-extractor``) also needs as many views
as lights (it takes ``rows = lights^2``). The factorization's passes run one
task per block on the compute engine (``--scheduler``); a Dask worker reads
its blocks from the store by path (:class:`StoreBlocks`).
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..formats.ubo2014_layout import colorspace_xml
from ..formats.ubo2014_writer import write_btf
from ..progress import ProgressFn
from ..store import open_store, read_conditions
from .params import ExportParams


@dataclasses.dataclass(frozen=True)
class StoreBlocks:
    """``read(start, stop)``: conditions start..stop of the store at ``path``, (b, H, W, C)
    float32; picklable, it opens the store once per process (a Dask worker's too)."""

    path: Path

    def __call__(self, start: int, stop: int) -> np.ndarray:
        return read_conditions(_opened(self.path), np.arange(start, stop))


@functools.lru_cache(maxsize=4)
def _opened(path: Path):
    return open_store(path)


def export_btf(
    store_path: str | Path,
    params: ExportParams,
    out: str | Path,
    progress: ProgressFn | None = None,
) -> dict:
    """Write every condition of a store as a DFMF or FMF1 ``.btf``, atomically.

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
        StoreBlocks(store.path),
        store.conditions,
        components=params.components,
        max_error=params.max_error,
        max_components=params.max_components,
        scalar=params.scalar,
        color_model=params.color_model,
        layout=params.layout,
        dynamic_range=params.dynamic_range,
        xml=colorspace_xml(colorspace),
        power_iterations=params.power_iterations,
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
