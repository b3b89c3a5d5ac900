"""The cosine factored out of every interpolation: each tap's gain.

Apart from :mod:`.conditions` so that the analysis, which blends conditions
the same way, imports no k-d tree or triangulation (scipy.spatial) for it.
"""

from __future__ import annotations

import numpy as np

#: Horizon guard of the cosine: a tap's texels are divided by max(cos theta_light, COS_GUARD).
COS_GUARD = float(np.cos(np.radians(85.0)))


def tap_gains(conditions: np.ndarray) -> np.ndarray:
    """(n,) float64 ``1 / max(cos theta_light, COS_GUARD)`` of condition rows (n, 4) radians.

    Captures hold ``cos(theta_light)`` (``docs/conventions.md``); the shading divides
    every tap by its own cosine, blends, and multiplies by the exact cosine of the
    query light (:func:`.shading.evaluate`), so the interpolation blends the BRDF-like
    part only. Taps lit within 5 degrees of the horizon are divided by cos 85 deg
    instead of their own (tiny) cosine, which would amplify their noise without bound.
    """
    return 1.0 / np.maximum(np.cos(np.asarray(conditions, dtype=np.float64)[:, 2]), COS_GUARD)
