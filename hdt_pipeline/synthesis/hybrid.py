"""Hybrid synthesis (Nealen & Alexa 2003): patches first, then pixels where they disagree.

Patches are placed exactly as by :func:`~.quilt.place_patches` (overlap search
and minimum-error cut), which keeps the exemplar's macro structure. With
``seams="graphcut"`` (the default) the placed map's seams are then moved all at
once by minimum cuts (:func:`~.graphcut.relocate_seams`), round the objects
rather than through them, and the overlap error is read off the new seams. Every
overlap texel whose error between the two patches that met there exceeds
``threshold`` (relative: 2 is the mean distance of unrelated texels) and that
lies within :data:`SEAM_BAND` texels of the seam (a jump of the source map; texels farther
in keep their patch, which their neighbours agree with) is then
re-synthesized pixel by pixel with k-coherent neighbourhood matching, in
raster order, ``passes`` times, so that the seams dissolve into texels that fit
both sides. Last, ``polish`` iterations of :func:`~.polish.polish` make the
windows across the seams ones the exemplar holds. The repetition remedy judges
the map before the polish: the polish breaks verbatim copies up along their
borders, which hides them from :mod:`.repetition`'s copy test, but leaves
their interiors, what an eye sees repeated (the columns of white specks of the
plain map of the ``ihc`` photograph stay as plain to see after it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..progress import ProgressFn, report
from ..threads import one_blas_thread
from ._kernels import refine_pixels
from .graphcut import relocate_seams, seam_overlap_error
from .pixel import k_coherence
from .polish import polish
from .prefetcher import Prefetcher
from .quilt import patches_as_run
from .remedy import descriptor_stride
from .repetition import distinctive_blocks
from .seams import near_seams

if TYPE_CHECKING:
    from .params import SynthesisParams

#: Re-synthesized texels lie at most this far from a jump of the source map.
SEAM_BAND = 1


def hybrid(
    feats: np.ndarray, params: SynthesisParams, progress: ProgressFn | None = None
) -> tuple[np.ndarray, SynthesisParams]:
    """Patch placement plus pixel re-synthesis of bad overlaps, then the polish:
    (height, width, 2) int32, and the parameters as run (:func:`~.quilt.patches_as_run`;
    the remedy measures each placed map after its re-synthesis, before the polish).

    The k-coherence sets (the same for every rung of the remedy) are computed on a
    worker thread while the patches are placed, when numba has more than one thread.
    """
    with one_blas_thread(), Prefetcher() as kcoh:
        kcoh.start(k_coherence, feats, params.k, params.radius)

        # the exemplar's distinctive blocks: the graph cut's penalty and the remedy share them
        cut = params.seams == "graphcut"
        distinct = (
            distinctive_blocks(feats, descriptor_stride(feats.shape[:2]))
            if cut and params.seam_repetition > 0
            else None
        )

        def resynthesize(smap: np.ndarray, over: np.ndarray, p: SynthesisParams) -> None:
            if cut:
                smap[...] = relocate_seams(feats, smap, distinct, p.seam_repetition, p.tileable)
                over[...] = seam_overlap_error(feats, smap, p.tileable)
            near = near_seams(smap, SEAM_BAND, p.tileable)
            marked = np.argwhere((over > p.threshold) & near).astype(np.int32)
            if not marked.size:
                return
            # a pass after the first skips the texels nothing near changed since their
            # last visit (``dirty``): they would choose again what they hold
            dirty = np.ones(smap.shape[:2], np.bool_)
            sets = kcoh.result()
            for it in range(p.passes):
                refine_pixels(smap, feats, sets, marked, p.radius, p.tileable, False, 0.0, dirty)
                report(progress, it + 1, p.passes, "re-synthesizing overlaps")

        smap, _, as_run = patches_as_run(feats, params, progress, resynthesize, distinct)
    # after the remedy's choice: the polish reassigns only texels near the seams and leaves
    # the patches' interiors, the copies an eye sees repeated, as they are
    return polish(feats, smap, as_run.polish, as_run.tileable, as_run.seed), as_run
