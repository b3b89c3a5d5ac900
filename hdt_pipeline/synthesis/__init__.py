"""BTF synthesis to any tile size: pixel-based, quilting and hybrid.

The public entry point is :func:`synthesize` (store in, ``synthesis/NAME``
group out); :data:`SYNTHESIS_METHODS` is the registry of the methods that turn
analysis features into a source map.
"""

from .. import lazy

#: public name -> the submodule defining it (imported on first use: :mod:`hdt_pipeline.lazy`)
_EXPORTS = {
    "SYNTHESIS_METHODS": "registry",
    "SynthesisParams": "params",
    "synthesize": "synthesize",
    "synthesize_map": "synthesize",
}
__all__ = sorted(_EXPORTS)
lazy.exports(__name__, _EXPORTS)
