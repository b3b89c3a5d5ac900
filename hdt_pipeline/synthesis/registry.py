"""The synthesis methods, registered once: name -> function.

Each method takes ``(features (H, W, K) float32, params, progress)`` and returns
the source map ``(params.height, params.width, 2)`` int32 of (row, col) into
the exemplar; :func:`~.synthesize.synthesize` dispatches on ``params.method``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..progress import ProgressFn
from .hybrid import hybrid
from .params import SynthesisParams
from .pixel import pixel
from .quilt import quilt

Method = Callable[[np.ndarray, SynthesisParams, ProgressFn | None], np.ndarray]

SYNTHESIS_METHODS: dict[str, Method] = {"pixel": pixel, "quilt": quilt, "hybrid": hybrid}
