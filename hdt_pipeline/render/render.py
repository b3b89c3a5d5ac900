"""Reference CPU rendering of an hdt asset: ``render(asset, params, out_exr, out_png)``.

Steps (each timed in the summary):

1. read the asset (:func:`hdt_pipeline.asset.read_asset`) and open the store the
   material names;
2. rasterize (:mod:`hdt_pipeline.raster`): triangle and perspective-correct
   barycentrics per sample; ``samples`` N = s x s per pixel, one at the centre of
   each of s x s equal sub-squares (stratified), the frame rasterized once per
   sub-pixel offset;
3. per covered sample (ordered pixel by pixel): texture coordinates and the BTF
   angles of the view and of every light, either interpolated from the asset's
   per-vertex angle primvars (``angles="vertex"``, the paper's way) or computed
   from the interpolated position, normal and tangent (``angles="pixel"``);
4. condition taps and weights (:mod:`hdt_pipeline.lookup.conditions`), one set a
   pixel when its samples' directions agree within
   :data:`hdt_pipeline.lookup.shading.SHARE_ANGLE` (``docs/interpolation.md``);
5. read *only* the conditions some pixel uses (``conditions_read`` of
   ``conditions_total`` in the summary);
6. gather: each tap's texel through the synthesis source map, the tile
   repeating (``frac(st)``), bilinear with wrap; the lights add up, each scaled by
   its irradiance (captures are for unit irradiance at normal incidence and
   already hold the cosine);
7. box filter: a pixel is the mean of its N samples (background samples count
   as 0; alpha = the covered fraction);
8. write the EXR (working space, tagged) and optionally the PNG (display/view).

Steps 3 to 6 are :mod:`hdt_pipeline.lookup.shading`, which the bake runs too.

A light below a pixel's horizon contributes nothing. With vertex angles, a
corner is below when its ``primvars:hdt:belowHorizonLight{i}`` flag is set (or,
without flags, when its theta is clamped at pi/2); the flag is interpolated, so
the terminator fades over one triangle as per-vertex shading does.
"""

from __future__ import annotations

import itertools
import math
import time
from pathlib import Path

import numpy as np

from ..asset import Scene, contract, read_asset
from ..colour import canonical_colorspace
from ..errors import StoreError
from ..lookup.conditions import build_interpolation
from ..lookup.shading import Texels, evaluate_rows, shading_inputs
from ..params import as_dict
from ..progress import ProgressFn, report
from ..raster import rasterize
from ..store import Store, open_source
from ..tiles import source_map
from .output import write_outputs
from .params import RenderParams


def working_colorspace(scene: Scene, store: Store) -> str:
    """The store's working colour space; the material's, if given, must agree."""
    working = store.attrs["colorspace"]["working"]
    config = store.attrs["colorspace"]["config"]
    claimed = scene.material.working_colorspace
    if claimed and canonical_colorspace(claimed, config, str(scene.path)) != canonical_colorspace(
        working, config, str(store.path)
    ):
        raise StoreError(
            str(scene.path),
            f"material says {claimed!r} but its store holds {working!r}",
            field=contract.WORKING_COLORSPACE,
        )
    return working


#: Most samples shaded in one lookup (bounds the taps' memory).
BATCH_SAMPLES = 2**20


def _pixel_batches(pix: np.ndarray, n_pixels: int, samples: int) -> list[slice]:
    """Slices of the pixel-sorted samples ``pix`` (m,) of whole pixels, each of at most
    BATCH_SAMPLES samples (or one pixel's)."""
    per = max(1, BATCH_SAMPLES // samples)
    cuts = np.append(np.searchsorted(pix, np.arange(0, n_pixels, per)), pix.size)
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(cuts) if b > a]


def _barycentrics(frames: list, pix: np.ndarray, sub: np.ndarray) -> np.ndarray:
    """(m, 3) float64 barycentrics of samples at pixels ``pix`` (m,) of the frames
    ``frames[sub]`` (one rasterized frame per sub-pixel offset), gathered for one batch."""
    bary = np.empty((pix.size, 3))
    for k, f in enumerate(frames):
        mine = sub == k
        bary[mine] = f.bary.reshape(-1, 3)[pix[mine]]
    return bary


def render_scene(
    scene: Scene, store: Store, params: RenderParams, progress: ProgressFn | None = None
) -> tuple[np.ndarray, dict]:
    """Render a scene already read.

    The samples of a pixel share its condition taps when their directions agree
    (:func:`hdt_pipeline.lookup.shading.shared_directions`); with one sample a pixel
    every sample is its own, as in the bake.

    Returns
    -------
    image : (H, W, 4) float32 RGBA in the store's working space (alpha = coverage)
    stats : dict with ``pixels_covered`` (by any sample), ``samples`` per pixel,
        ``conditions_read``, ``conditions_total``, ``seconds`` per step
    """
    channels = store.shape[2]
    if channels not in (1, 3):
        raise StoreError(str(store.path), f"can render 1 or 3 channels, store has {channels}")
    seconds = {}
    clock = time.perf_counter()

    def lap(name: str, done: int) -> None:
        nonlocal clock
        now = time.perf_counter()
        seconds[name] = round(seconds.get(name, 0.0) + now - clock, 4)
        clock = now
        report(progress, done, 5, name)

    smap = source_map(store, scene.material.synthesis)
    method = build_interpolation(params.interp, store.conditions)
    lap("setup", 1)
    side = math.isqrt(params.samples)
    offsets = [
        ((i + 0.5) / side - 0.5, (j + 0.5) / side - 0.5) for j in range(side) for i in range(side)
    ]
    n_pixels = params.height * params.width
    frames = [
        rasterize(scene.points, scene.camera, params.width, params.height, scene.cull, off)
        for off in offsets
    ]
    faces = np.stack([f.face.ravel() for f in frames])  # (N, H * W)
    pix, sub = np.nonzero(faces.T >= 0)  # pixel-major, each pixel's offsets in order
    face = faces[sub, pix]
    del faces
    lap("raster", 2)
    image = np.zeros((n_pixels, 4), np.float64)
    used = np.zeros(store.n, bool)
    texels = Texels(store)  # read once for every batch
    for part in _pixel_batches(pix, n_pixels, len(offsets)):
        p = pix[part]
        first = np.flatnonzero(np.diff(p, prepend=-1))  # the pixels' first samples
        shading = shading_inputs(
            scene, face[part], _barycentrics(frames, pix[part], sub[part]), params.angles, channels
        )
        lap("angles", 3)
        values, rows = evaluate_rows(
            store,
            smap,
            method,
            shading.st,
            shading.view,
            shading.light,
            shading.scale,
            texels,
            np.append(first, p.size).astype(np.int64),
        )
        used[rows] = True
        lap("lookup", 4)
        rgb = values if channels == 3 else np.repeat(values, 3, axis=1)
        # a pixel's samples summed in offset order
        image[p[first], :3] += np.add.reduceat(rgb.astype(np.float64), first, axis=0)
        image[p[first], 3] += np.diff(np.append(first, p.size))
        lap("compose", 4)
    report(progress, 5, 5, "compose")
    image = (image / len(offsets)).astype(np.float32)
    stats = {
        "pixels_covered": int(np.count_nonzero(np.diff(pix)) + min(pix.size, 1)),
        "samples": params.samples,
        "conditions_read": int(used.sum()),
        "conditions_total": store.n,
        "seconds": seconds,
    }
    return image.reshape(params.height, params.width, 4), stats


def render(
    asset_path: str | Path,
    params: RenderParams,
    out_exr: str | Path,
    out_png: str | Path | None = None,
    progress: ProgressFn | None = None,
) -> dict:
    """Render an asset to an EXR (and a PNG) and return a JSON-ready summary.

    Parameters
    ----------
    asset_path : the USD asset written by ``hdt map``
    params : :class:`RenderParams`
    out_exr : RGBA float EXR, scene-linear in the store's working space, tagged
    out_png : optional 8-bit PNG through ``params.display`` / ``params.view``
    progress : progress callback

    Raises
    ------
    InputError : a bad asset, store or parameter; nothing is written then.
    """
    start = time.perf_counter()
    scene = read_asset(asset_path, params.time, angles=params.angles == "vertex")
    store = open_source(scene.material.store)  # a store, or a .btf read in place
    colorspace = working_colorspace(scene, store)
    image, stats = render_scene(scene, store, params, progress)
    written = write_outputs(
        image,
        colorspace,
        out_exr,
        out_png,
        store.attrs["colorspace"]["config"],
        params.display,
        params.view,
    )
    return {
        "asset": str(asset_path),
        "store": str(store.path),
        **written,
        "params": as_dict(params),
        "triangles": scene.n_triangles,
        "lights": len(scene.lights),
        "colorspace": colorspace,
        **stats,
        "seconds_total": round(time.perf_counter() - start, 4),
    }
