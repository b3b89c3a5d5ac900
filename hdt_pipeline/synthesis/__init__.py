"""BTF synthesis to any tile size: pixel-based, quilting and hybrid.

The public entry point is :func:`synthesize` (store in, ``synthesis/NAME``
group out); :data:`SYNTHESIS_METHODS` is the registry of the methods that turn
analysis features into a source map.
"""

from .params import SynthesisParams
from .registry import SYNTHESIS_METHODS
from .synthesize import synthesize, synthesize_map

__all__ = ["SYNTHESIS_METHODS", "SynthesisParams", "synthesize", "synthesize_map"]
