"""What the renderer, the bake, the map and the tile gather read texels from: a store or a
``.btf``.

Those readers need only a small interface, :class:`TexelSource`: the
conditions, the texel shape, the colour attributes and ``read_conditions``.
A :class:`~.reader.Store` has it; :class:`BtfSource` gives a UBO2014 ``.btf``
file (:mod:`hdt_pipeline.formats.ubo2014_reader`) the same interface, so a
factorized delivery renders, maps (``hdt map``, flattened or as a USD override
layer) and packages (``hdt package --target osl``) without being ingested.
:func:`open_source` picks by path, and :func:`~.reader.read_conditions`
dispatches to the source's own ``read_conditions`` for anything that is not a store.

A ``.btf`` holds no synthesis (``--synthesis none`` only), its values are in
the colour space the writer declared in its XML (else linear Rec.709), under
the built-in OCIO config.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from ..colour_names import DEFAULT_CONFIG, LINEAR_REC709
from ..grids import Grid, grid_from_conditions
from .reader import Store, open_store

#: File suffix read as a factorized UBO2014 file.
BTF_SUFFIX = ".btf"


class TexelSource(Protocol):
    """The reads a renderer makes of its BTF.

    Attributes
    ----------
    path : Path
    conditions : (n, 4) float64 radians
    shape : (H, W, C) of one condition
    attrs : {"colorspace": {"config", "working"}, "grid": name, ...}
    """

    path: Path
    conditions: np.ndarray
    shape: tuple[int, int, int]
    attrs: dict

    @property
    def n(self) -> int: ...

    def read_conditions(self, index) -> np.ndarray:
        """(k, H, W, C) float32 for a sequence of rows, (H, W, C) for an int."""
        ...


class BtfSource:
    """A ``.btf`` file as a :class:`TexelSource` (memory-mapped, decoded per request)."""

    def __init__(self, path: str | Path) -> None:
        from ..formats.ubo2014_layout import declared_colorspace
        from ..formats.ubo2014_reader import BtfReader

        self.path = Path(path)
        self._reader = BtfReader(self.path)
        h = self._reader.header
        self.conditions = np.asarray(self._reader.conditions)
        self.shape = (h.height, h.width, h.n_channels)
        self.dtype = "float32"
        working = declared_colorspace(h) or LINEAR_REC709
        self.attrs = {
            "format": "ubo2014",
            "grid": self._reader.grid_name or "btf",
            "colorspace": {"config": DEFAULT_CONFIG, "input": [working], "working": working},
        }

    @property
    def n(self) -> int:
        return int(self.conditions.shape[0])

    @property
    def grid(self) -> Grid:
        return grid_from_conditions(self.conditions, name=self.attrs["grid"])

    def read_conditions(self, index) -> np.ndarray:
        """Decoded conditions: (k, H, W, C) float32, or (H, W, C) for a scalar index."""
        if np.isscalar(index):
            return self._reader.read_condition(int(index))
        idx = np.asarray(index, dtype=np.int64).reshape(-1)
        if idx.size == 0:
            return np.empty((0, *self.shape), np.float32)
        return self._reader.read_conditions(idx)


def open_source(path: str | Path) -> Store | BtfSource:
    """A store (``NAME.hdt``) or a ``.btf`` file, opened for reading texels.

    Raises
    ------
    StoreError / FormatError : not a store, or a malformed ``.btf``.
    """
    path = Path(path)
    if path.suffix.lower() == BTF_SUFFIX and not path.is_dir():
        return BtfSource(path)
    return open_store(path)
