"""hdt_pipeline: measured materials (bidirectional textures) from capture to a shaded asset.

Stages (each a function here and an ``hdt`` subcommand): capture, ingest,
analyze, synthesize, map, render; ``hdt run`` chains them from a pipeline file.
"""

__version__ = "0.1.0"

from . import usd_plugin  # noqa: F401  (registers the HdtMaterialAPI USD schema)
