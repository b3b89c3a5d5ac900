"""The tests' use of Blender: :mod:`hdt_pipeline.blender.driver` and a skip marker naming why."""

from __future__ import annotations

import pytest

from hdt_pipeline.blender.driver import why_not

_REASON = why_not()
#: skips a test when no Blender Python with ``bpy`` runs here (``make blender-venv``)
needs_blender = pytest.mark.skipif(bool(_REASON), reason=_REASON or "bpy runs")
