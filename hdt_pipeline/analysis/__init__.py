"""Importance analysis: which conditions matter, and the features synthesis matches on.

Public entry point :func:`analyze` (and its :class:`AnalysisParams`); the
ranking methods are registered in :data:`ANALYSIS_METHODS`.
"""

from .analyze import analyze
from .params import AnalysisParams
from .ranking import ANALYSIS_METHODS

__all__ = ["ANALYSIS_METHODS", "AnalysisParams", "analyze"]
