"""Importance analysis: which conditions matter, and the features synthesis matches on.

Public entry point :func:`analyze` (and its :class:`AnalysisParams`); the
ranking methods are registered in :data:`ANALYSIS_METHODS`.
"""

from .. import lazy

#: public name -> the submodule defining it (imported on first use: :mod:`hdt_pipeline.lazy`)
_EXPORTS = {
    "ANALYSIS_METHODS": "registry",
    "AnalysisParams": "params",
    "analyze": "analyze",
}
__all__ = sorted(_EXPORTS)
lazy.exports(__name__, _EXPORTS)
