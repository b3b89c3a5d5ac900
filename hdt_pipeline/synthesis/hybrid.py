"""Hybrid synthesis (Nealen & Alexa 2003): patches first, then pixels where they disagree.

Patches are placed exactly as by :func:`~.quilt.place_patches` (overlap search
and minimum-error cut), which keeps the exemplar's macro structure. Every
overlap texel whose error between the two patches that met there exceeds
``threshold`` (relative: 2 is the mean distance of unrelated texels) and that
lies within :data:`SEAM_BAND` texels of the seam (a jump of the source map; texels farther
in keep their patch, which their neighbours agree with) is then
re-synthesized pixel by pixel with k-coherent neighbourhood matching, in
raster order, ``passes`` times, so that the seams dissolve into texels that fit
both sides.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from ..progress import ProgressFn, report
from ._kernels import refine_pixels
from .metrics import edge_continuity
from .pixel import k_coherence
from .quilt import patches_as_run

if TYPE_CHECKING:
    from .params import SynthesisParams

#: Re-synthesized texels lie at most this far from a jump of the source map.
SEAM_BAND = 1


def near_seams(smap: np.ndarray, radius: int, wrap: bool) -> np.ndarray:
    """Texels within ``radius`` (square neighbourhood) of a jump of the source map.

    A texel is at a jump when its right or lower neighbour (across the wrap when
    ``wrap``) is not its exemplar neighbour; both texels of the edge count.

    Returns
    -------
    (Ho, Wo) bool.
    """
    cont, valid = edge_continuity(smap, wrap)
    edge = valid & ~cont
    jump = edge[0] | np.roll(edge[0], 1, axis=1) | edge[1] | np.roll(edge[1], 1, axis=0)
    pad = np.pad(jump, radius, mode="wrap" if wrap else "constant")
    grown = ndimage.maximum_filter(pad, size=2 * radius + 1, mode="constant")
    return grown[radius:-radius, radius:-radius]


def hybrid(
    feats: np.ndarray, params: SynthesisParams, progress: ProgressFn | None = None
) -> tuple[np.ndarray, SynthesisParams]:
    """Patch placement plus pixel re-synthesis of bad overlaps: (height, width, 2) int32,
    and the parameters as run (:func:`~.quilt.patches_as_run`)."""
    smap, over, as_run = patches_as_run(feats, params, progress)
    near = near_seams(smap, SEAM_BAND, params.tileable)
    marked = np.argwhere((over > params.threshold) & near).astype(np.int32)
    if marked.size:
        kcoh = k_coherence(feats, params.k, params.radius)
        for it in range(params.passes):
            refine_pixels(smap, feats, kcoh, marked, params.radius, params.tileable, False)
            report(progress, it + 1, params.passes, "re-synthesizing overlaps")
    return smap, as_run
