"""hdt_pipeline: measured materials (bidirectional textures) from capture to a shaded asset.

Stages (each a function here and an ``hdt`` subcommand): capture, ingest,
analyze, synthesize, map, render; ``hdt run`` chains them from a pipeline file.
"""

__version__ = "0.1.0"

import os

# numba's parallel kernels try the TBB threading layer first; the TBB that pymeshlab and
# USD load is older than numba accepts, which only costs a warning (an error under the
# tests) before numba falls back to OpenMP. Try OpenMP first (read when numba loads).
os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp tbb workqueue")

from . import usd_plugin  # noqa: F401  (registers the HdtMaterialAPI USD schema)
