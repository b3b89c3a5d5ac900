"""Bake the BTF an asset's camera and lights see into a texture in UV space.

The bake is the renderer's estimate, texel by texel. The texels of the st
rectangle of the mesh (row 0 at the top = the largest t) are rasterized in UV
space by the one rasterizer (:func:`hdt_pipeline.raster.rasterize_uv`), and
each covered texel centre is shaded by :mod:`hdt_pipeline.lookup.shading` from
the asset's per-corner angles, as ``hdt render --angles vertex`` shades a pixel
that sees the same surface point:

1. the UV triangle covering the texel centre and its barycentric weights;
2. the per-corner view and light directions (rebuilt from the corners'
   theta, phi in the local frame) interpolated over the triangle as vectors,
   so phi never wraps through 0 wrongly;
3. the condition taps and weights of the interpolation (``nearest`` unless
   asked otherwise: the nearest (view, light) pair of the store);
4. the tile texel at the interpolated st, ``row = (1 - frac(t)) * H``,
   ``col = frac(s) * W``, bilinear over the repeating tile, each tap gathered
   through the synthesis source map into the exemplar;
5. the sum over lights of their radiance times that value; a light below the
   horizon at a corner fades over the triangle (the interpolated flag).

Texels no triangle covers are filled from the nearest covered texel within
``GUTTER`` pixels (so mip-mapping does not bleed black into the charts),
then left black.
"""

from __future__ import annotations

import time

import numpy as np

from ..asset import Scene
from ..errors import StoreError
from ..lookup.conditions import build_interpolation
from ..lookup.shading import evaluate, shading_inputs
from ..progress import ProgressFn, report
from ..raster import rasterize_uv
from ..store import Store
from ..tiles import source_map

#: pixels of dilation around the charts
GUTTER = 4
#: the condition lookup of a bake unless asked otherwise
DEFAULT_INTERP = "nearest"


def bake_shape(st: np.ndarray, size: int) -> tuple[int, int]:
    """(height, width) of a bake of the st rectangle of ``st`` (..., 2): its longer
    side gets ``size`` pixels."""
    st = np.asarray(st).reshape(-1, 2)
    span = np.maximum(st.max(axis=0) - st.min(axis=0), 1e-12)
    if span[0] >= span[1]:
        return max(1, round(size * span[1] / span[0])), size
    return size, max(1, round(size * span[0] / span[1]))


def bake_texture(
    scene: Scene,
    store: Store,
    size: int,
    interp: str = DEFAULT_INTERP,
    progress: ProgressFn | None = None,
) -> tuple[np.ndarray, dict]:
    """The baked texture of a scene (its angles, lights and synthesis) and what it covers.

    Parameters
    ----------
    scene : with per-corner angles (``view_dirs``, ``light_dirs``, ``light_below``)
    store : the store the material names
    size : pixels along the longer side
    interp : a condition lookup of :data:`hdt_pipeline.lookup.registry.INTERPOLATIONS`

    Returns
    -------
    pixels : (H, W, C) float32 in the store's working colour space, row 0 = top
    info : dict with ``st_lo``, ``st_hi`` (the covered st rectangle), ``width``,
        ``height``, ``coverage`` (fraction of texels on a triangle), ``interp``,
        ``conditions_used`` and ``seconds``
    """
    t0 = time.perf_counter()
    channels = store.shape[2]
    if channels not in (1, 3):
        raise StoreError(str(store.path), f"can bake 1 or 3 channels, store has {channels}")
    st = scene.st
    lo, hi = st.reshape(-1, 2).min(axis=0), st.reshape(-1, 2).max(axis=0)
    span = np.maximum(hi - lo, 1e-12)
    height, width = bake_shape(st, size)
    report(progress, 0, 2, "bake raster")
    corner_xy = np.empty_like(st)
    corner_xy[..., 0] = (st[..., 0] - lo[0]) / span[0] * width
    corner_xy[..., 1] = (hi[1] - st[..., 1]) / span[1] * height
    frame = rasterize_uv(corner_xy, width, height)
    pix = np.flatnonzero(frame.covered.ravel())
    face = frame.face.ravel()[pix]
    bary = frame.bary.reshape(-1, 3)[pix]

    report(progress, 1, 2, "bake lookup")
    shading = shading_inputs(scene, face, bary, "vertex", channels)
    values, n_read = evaluate(
        store,
        source_map(store, scene.material.synthesis),
        build_interpolation(interp, store.conditions),
        shading.st,
        shading.view,
        shading.light,
        shading.scale,
    )
    image = np.zeros((height * width, channels), dtype=np.float32)
    image[pix] = values
    image = _dilate(image.reshape(height, width, channels), frame.covered)
    report(progress, 2, 2, "bake")
    info = {
        "st_lo": [float(x) for x in lo],
        "st_hi": [float(x) for x in hi],
        "width": width,
        "height": height,
        "coverage": float(pix.size / (width * height)),
        "interp": interp,
        "conditions_used": n_read,
        "seconds": time.perf_counter() - t0,
    }
    return image, info


def _dilate(image: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """Copy the nearest covered texel into uncovered texels within GUTTER pixels."""
    if covered.all() or not covered.any():
        return image
    # here, not at the top: importing scipy.ndimage costs 0.4-0.75 s of CPU
    from scipy.ndimage import distance_transform_edt

    dist, (ri, ci) = distance_transform_edt(~covered, return_indices=True)
    fill = (~covered) & (dist <= GUTTER)
    image[fill] = image[ri[fill], ci[fill]]
    return image
