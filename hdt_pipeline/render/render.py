"""Reference CPU rendering of an hdt asset: ``render(asset, params, out_exr, out_png)``.

Steps (each timed in the summary):

1. read the scene (:mod:`.scene`) and open the store the material names;
2. rasterize (:mod:`.raster`): triangle and perspective-correct barycentrics per pixel;
3. per visible pixel: texture coordinates and the BTF angles of the view and of
   every light, either interpolated from the asset's per-vertex angle primvars
   (``angles="vertex"``, the paper's way) or computed from the interpolated
   position, normal and tangent (``angles="pixel"``);
4. condition taps and weights (:mod:`.interpolation`);
5. read *only* the conditions some pixel uses (``conditions_read`` of
   ``conditions_total`` in the summary);
6. gather: each tap's texel through the synthesis source map, the tile
   repeating (``frac(st)``), bilinear with wrap; the lights add up, each scaled by
   its irradiance (captures are for unit irradiance at normal incidence and
   already hold the cosine);
7. write the EXR (working space, tagged) and optionally the PNG (display/view).

A light below a pixel's horizon contributes nothing. With vertex angles, a
corner is below when its ``primvars:hdt:belowHorizonLight{i}`` flag is set (or,
without flags, when its theta is clamped at pi/2); the flag is interpolated, so
the terminator fades over one triangle as per-vertex shading does.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from ..colour import canonical_colorspace
from ..errors import StoreError
from ..params import as_dict
from ..progress import ProgressFn, report
from ..store import Store, open_store, read_conditions
from ..tiles import source_map
from . import _lookup
from .angles import local_frame, to_local, unit
from .interpolation import build_interpolation
from .output import write_outputs
from .params import RenderParams
from .raster import interpolate, rasterize
from .scene import Scene, read_scene


@dataclasses.dataclass(frozen=True)
class Shading:
    """What the visible pixels need from the BTF (m = visible pixels, L = lights).

    st : (m, 2) float64 tile coordinates
    view : (m, 3) float64 unit vector of the view in the local frame (on or above the horizon)
    light : (m, L, 3) float64 the same for every light
    scale : (m, L, C) float64 irradiance per light and channel (0 = unlit)
    """

    st: np.ndarray
    view: np.ndarray
    light: np.ndarray
    scale: np.ndarray


def _radiance(scene: Scene, channels: int) -> np.ndarray:
    """(L, C) light radiance in the store's channels (grey stores take the mean)."""
    rad = np.stack([li.radiance for li in scene.lights])
    return rad.mean(axis=1, keepdims=True) if channels == 1 else rad


def _vertex_shading(scene: Scene, face, bary, channels: int) -> Shading:
    rad = _radiance(scene, channels)
    lights, scales = [], []
    for i in range(len(scene.lights)):
        d, up = _lookup.interpolate_directions(scene.light_dirs[i], face, bary)
        lit = (1.0 - interpolate(scene.light_below[i], face, bary)) * up
        lights.append(d)
        scales.append(lit[:, None] * rad[i])
    return Shading(
        st=interpolate(scene.st, face, bary),
        view=_lookup.interpolate_directions(scene.view_dirs, face, bary)[0],
        light=np.stack(lights, axis=1),
        scale=np.stack(scales, axis=1),
    )


def _pixel_shading(scene: Scene, face, bary, channels: int) -> Shading:
    pos = interpolate(scene.points, face, bary)
    sign = np.where(interpolate(scene.signs, face, bary) < 0.0, -1.0, 1.0)
    frame = local_frame(
        interpolate(scene.normals, face, bary), interpolate(scene.tangents, face, bary), sign
    )
    rad = _radiance(scene, channels)
    lights, scales = [], []
    for i, light in enumerate(scene.lights):
        if light.kind == "distant":
            d = np.broadcast_to(light.vector, pos.shape)
            falloff = np.ones(pos.shape[0])
        else:
            to_light = light.vector - pos
            d2 = np.maximum(np.sum(to_light * to_light, axis=1), 1e-300)
            d = to_light / np.sqrt(d2)[:, None]
            falloff = 1.0 / d2
        local, up = _lookup.above_horizon(to_local(d, frame))
        lights.append(local)
        scales.append((up * falloff)[:, None] * rad[i])
    view = _lookup.above_horizon(to_local(unit(scene.camera.position - pos), frame))[0]
    return Shading(
        st=interpolate(scene.st, face, bary),
        view=view,
        light=np.stack(lights, axis=1),
        scale=np.stack(scales, axis=1),
    )


def shading_inputs(scene: Scene, face: np.ndarray, bary: np.ndarray, mode: str, channels: int):
    """The :class:`Shading` of pixels seeing triangles ``face`` (m,) at ``bary`` (m, 3)."""
    return (_vertex_shading if mode == "vertex" else _pixel_shading)(scene, face, bary, channels)


def evaluate(
    store: Store,
    smap: np.ndarray,
    method,
    st: np.ndarray,
    view: np.ndarray,
    light: np.ndarray,
    scale: np.ndarray,
) -> tuple[np.ndarray, int]:
    """BTF values of queries, reading only the conditions they use.

    Parameters
    ----------
    store, smap : the store and the tile's source map (Ho, Wo, 2) int32
    method : a built interpolation (:func:`.interpolation.build_interpolation`)
    st : (m, 2) tile coordinates; view : (m, 3), light : (m, L, 3) unit local vectors
    scale : (m, L, C) per-light factor (0 skips the light there)

    Returns
    -------
    values : (m, C) float32; conditions_read : int
    """
    idx, w = method.taps(view, light)
    scale = np.ascontiguousarray(scale, dtype=np.float64)
    used = np.flatnonzero(_lookup.used_rows(idx, w, scale, store.n))
    texels = read_conditions(store, used)
    row_of = np.zeros(store.n, np.int64)
    row_of[used] = np.arange(used.size)
    values = _lookup.shade(
        np.ascontiguousarray(st, dtype=np.float64),
        idx,
        w,
        scale,
        row_of,
        np.ascontiguousarray(texels, dtype=np.float32),
        np.ascontiguousarray(smap, dtype=np.int32),
    )
    return values, int(used.size)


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
            field="hdt:workingColorSpace",
        )
    return working


def render_scene(
    scene: Scene, store: Store, params: RenderParams, progress: ProgressFn | None = None
) -> tuple[np.ndarray, dict]:
    """Render a scene already read.

    Returns
    -------
    image : (H, W, 4) float32 RGBA in the store's working space (alpha = coverage)
    stats : dict with ``pixels_covered``, ``conditions_read``, ``conditions_total``,
        ``seconds`` per step
    """
    channels = store.shape[2]
    if channels not in (1, 3):
        raise StoreError(str(store.path), f"can render 1 or 3 channels, store has {channels}")
    seconds = {}
    clock = time.perf_counter()

    def lap(name: str, done: int) -> None:
        nonlocal clock
        now = time.perf_counter()
        seconds[name] = round(now - clock, 4)
        clock = now
        report(progress, done, 5, name)

    smap = source_map(store, scene.material.synthesis)
    method = build_interpolation(params.interp, store.conditions)
    lap("setup", 1)
    frame = rasterize(scene.points, scene.camera, params.width, params.height, scene.cull)
    lap("raster", 2)
    covered = np.flatnonzero(frame.covered)
    face = frame.face.ravel()[covered]
    bary = frame.bary.reshape(-1, 3)[covered]
    shading = shading_inputs(scene, face, bary, params.angles, channels)
    lap("angles", 3)
    values, n_read = evaluate(
        store, smap, method, shading.st, shading.view, shading.light, shading.scale
    )
    lap("lookup", 4)
    image = np.zeros((params.height * params.width, 4), np.float32)
    image[covered, :3] = values if channels == 3 else np.repeat(values, 3, axis=1)
    image[covered, 3] = 1.0
    lap("compose", 5)
    stats = {
        "pixels_covered": int(covered.size),
        "conditions_read": n_read,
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
    scene = read_scene(asset_path, params.time, angles=params.angles == "vertex")
    store = open_store(scene.material.store)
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
