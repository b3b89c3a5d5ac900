"""Reference CPU rendering of an hdt asset: ``render(asset, params, out_exr, out_png)``.

Steps (each timed in the summary):

1. read the asset (:func:`hdt_pipeline.asset.read_asset`) and open the store the
   material names;
2. rasterize (:mod:`hdt_pipeline.raster`): triangle and perspective-correct
   barycentrics per sample; ``samples`` N = s x s per pixel, one at the centre of
   each of s x s equal sub-squares (stratified), the triangles set up once and
   every sub-pixel frame drawn band by band of image rows; steps 3 to 7 run on one
   band at a time (:data:`BAND_SAMPLES` samples), so the working set does not grow
   with the picture;
3. per covered sample (ordered pixel by pixel, the pixels block by block): texture
   coordinates and the BTF angles of the view and of every light, either
   interpolated from the asset's per-vertex angle primvars (``angles="vertex"``,
   the paper's way) or computed from the interpolated position, normal and tangent
   (``angles="pixel"``);
4. condition taps and weights (:mod:`hdt_pipeline.lookup.conditions`), one set a
   block of :data:`SHARE_BLOCK` x :data:`SHARE_BLOCK` pixels, or else a pixel, when
   its samples' directions agree within
   :data:`hdt_pipeline.lookup.shading.SHARE_ANGLE` (``docs/interpolation.md``; with
   several samples a pixel);
5. read *only* the conditions some pixel uses (``conditions_read`` of
   ``conditions_total`` in the summary);
6. gather: each tap's texel through the synthesis source map, the tile
   repeating (``frac(st)``), bilinear with wrap; the lights add up, each scaled by
   its irradiance (captures are for unit irradiance at normal incidence and
   already hold the cosine);
7. box filter: a pixel is the mean of its N samples (background samples count
   as 0; alpha = the covered fraction);
8. write the EXR (working space, tagged) and optionally the PNG (display/view),
   whose display transform runs on each band as it is done (:mod:`.output`).

Steps 3 to 6 are :mod:`hdt_pipeline.lookup.shading`, which the bake runs too.

A light below a pixel's horizon contributes nothing. With vertex angles, a
corner is below when its ``primvars:hdt:belowHorizonLight{i}`` flag is set (or,
without flags, when its theta is clamped at pi/2); the flag is interpolated, so
the terminator fades over one triangle as per-vertex shading does.
"""

from __future__ import annotations

import contextlib
import functools
import math
import time
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np

from ..asset import Scene, contract, read_asset
from ..asset.prefetch import opening
from ..colour import canonical_colorspace
from ..errors import StoreError
from ..jit import load_cached
from ..lookup.conditions import build_interpolation
from ..lookup.shading import Texels, evaluate_rows, kernels, shading_inputs
from ..params import as_dict
from ..progress import ProgressFn, report
from ..raster import RENDER_KERNELS, project
from ..store import Store, open_source
from ..tiles import source_map
from .output import DisplayRows, write_outputs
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


#: Most sub-pixel samples (covered or not) in one band of rows: the render's working set.
BAND_SAMPLES = 2**20


def band_rows(width: int, samples: int) -> int:
    """Rows of a band: as many as hold at most BAND_SAMPLES samples, at least one."""
    return max(1, BAND_SAMPLES // (width * samples))


#: Side of the square blocks of pixels whose samples may share their condition taps
#: (:func:`hdt_pipeline.lookup.shading.shared_directions`).
SHARE_BLOCK = 2


@functools.lru_cache(maxsize=4)  # a frame's bands have one or two shapes
def pixel_blocks(rows: int, width: int, side: int = SHARE_BLOCK) -> tuple[np.ndarray, np.ndarray]:
    """A band's pixels block by block: ``side`` x ``side`` blocks in row-major order, a
    block's pixels row-major (the blocks of the last row and column may be cut).

    Returns
    -------
    order : (rows * width,) int64 the pixels' row-major indices in that order
    block : (rows * width,) int64 the block of each pixel, by row-major index
    """
    y, x = np.divmod(np.arange(rows * width, dtype=np.int64), width)
    block = (y // side) * -(-width // side) + x // side
    order = np.argsort(block, kind="stable")
    order.flags.writeable = block.flags.writeable = False
    return order, block


def render_scene(
    scene: Scene,
    store: Store,
    params: RenderParams,
    progress: ProgressFn | None = None,
    rows: int | None = None,
    done: Callable[[np.ndarray, int, int], None] | None = None,
) -> tuple[np.ndarray, dict]:
    """Render a scene already read, band by band of ``rows`` image rows (default
    :func:`band_rows`; rounded up to whole blocks of :data:`SHARE_BLOCK` rows); the
    image does not depend on the band size. ``done(image, row0, row1)`` is called as
    each band's rows are final (the PNG's display transform starts on them,
    :class:`.output.DisplayRows`).

    With several samples a pixel, the samples of a :data:`SHARE_BLOCK` x
    :data:`SHARE_BLOCK` block of pixels share one set of condition taps when all their
    directions agree, else those of each pixel do when theirs agree
    (:func:`hdt_pipeline.lookup.shading.shared_directions`); with one sample a pixel
    every sample is its own, as in the bake. A band holds whole blocks, the blocks
    anchored at the frame's first row, so the groups do not depend on the bands.

    Memory: besides the scene, the set-up triangles ((T, 2, 3, 3) float64 twice)
    and the image, one band at a time: its sub-pixel frames (36 bytes a sample)
    and the shading of its covered samples, at most BAND_SAMPLES of them by default.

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
    offsets = np.array(
        [((i + 0.5) / side - 0.5, (j + 0.5) / side - 0.5) for j in range(side) for i in range(side)]
    )
    n_sub = len(offsets)
    height, width = params.height, params.width
    screen = project(scene.points, scene.camera, width, height, scene.cull)
    lap("raster", 1)
    image = np.empty((height, width, 4), np.float32)
    used = np.zeros(store.n, bool)
    texels = Texels(store)  # read once for every band
    covered = 0
    rows = -(-(rows or band_rows(width, n_sub)) // SHARE_BLOCK) * SHARE_BLOCK
    for row0 in range(0, height, rows):
        row1 = min(row0 + rows, height)
        part = 1 + 3 * row1 // height  # progress: 1 .. 4 of 5 through the bands
        face, bary, _ = screen.band(offsets, row0, row1)  # (N, R, W), (N, R, W, 3)
        n_pixels = (row1 - row0) * width
        faces = face.reshape(n_sub, n_pixels)
        order, block = pixel_blocks(row1 - row0, width)
        # pixel-major in blocks of pixels, each pixel's offsets in order; at = the samples
        # in the frames' layout
        pos, sub = np.nonzero(faces.T[order] >= 0)
        pix = order[pos]
        at = sub * n_pixels + pix
        lap("raster", part)
        sums = np.zeros((n_pixels, 4), np.float64)
        if pix.size:
            first = np.flatnonzero(np.diff(pos, prepend=-1))  # the pixels' first samples
            # the blocks' first pixels (with one sample a pixel, every sample alone)
            blocks = np.flatnonzero(np.diff(block[pix[first]], prepend=-1)) if n_sub > 1 else None
            covered += first.size
            shading = shading_inputs(
                scene,
                faces.reshape(-1)[at],
                np.take(bary.reshape(-1, 3), at, axis=0),
                params.angles,
                channels,
            )
            lap("angles", part)
            values, rows_read = evaluate_rows(
                store,
                smap,
                method,
                shading.st,
                shading.view,
                shading.light,
                shading.scale,
                texels,
                np.append(first, pix.size).astype(np.int64),
                None if blocks is None else np.append(blocks, first.size).astype(np.int64),
            )
            used[rows_read] = True
            lap("lookup", part)
            rgb = values if channels == 3 else np.repeat(values, 3, axis=1)
            # a pixel's samples summed in offset order
            sums[pix[first], :3] += np.add.reduceat(rgb.astype(np.float64), first, axis=0)
            sums[pix[first], 3] += np.diff(np.append(first, pix.size))
        image[row0:row1] = (sums / n_sub).astype(np.float32).reshape(row1 - row0, width, 4)
        if done is not None:
            done(image, row0, row1)
        lap("compose", part)
    report(progress, 5, 5, "compose")
    stats = {
        "pixels_covered": covered,
        "samples": params.samples,
        "conditions_read": int(used.sum()),
        "conditions_total": store.n,
        "seconds": seconds,
    }
    return image, stats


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
    # while a stage opened ahead is parsed (a text asset), the kernels load from the cache
    load_cached(
        (*RENDER_KERNELS, *kernels(params.interp, params.angles)), lambda: opening(asset_path)
    )
    scene = read_asset(asset_path, params.time, angles=params.angles == "vertex")
    store = open_source(scene.material.store)  # a store, or a .btf read in place
    colorspace = working_colorspace(scene, store)
    config = store.attrs["colorspace"]["config"]
    workers = numba.get_num_threads()
    with (
        contextlib.nullcontext()
        if out_png is None
        else DisplayRows(
            (params.height, params.width), colorspace, params.display, params.view, config, workers
        )
    ) as display:
        image, stats = render_scene(
            scene, store, params, progress, done=None if display is None else display.add
        )
        written = write_outputs(
            image,
            colorspace,
            out_exr,
            out_png,
            config,
            params.display,
            params.view,
            workers,
            display,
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
