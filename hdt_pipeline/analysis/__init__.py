"""Importance analysis: which conditions matter, and the features synthesis matches on.

Public entry point :func:`analyze` (and its :class:`AnalysisParams`); the
ranking methods are registered in :data:`METHODS`.
"""

from .analyze import AnalysisParams, analyze
from .ranking import METHODS

__all__ = ["METHODS", "AnalysisParams", "analyze"]
