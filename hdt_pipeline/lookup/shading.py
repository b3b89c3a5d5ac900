"""BTF values at samples of an asset's surface: the estimate the renderer draws per
pixel and the bake per texel (the same code, so the two agree to the last bit).

A sample is a triangle and barycentrics on it (from :mod:`hdt_pipeline.raster`).
:func:`shading_inputs` gives its tile coordinates, the local view and light
vectors and each light's irradiance; :func:`evaluate` looks the BTF up there:
condition taps and weights (:mod:`.conditions`), then the texels of *only* the
conditions used, through the synthesis source map, bilinear over the repeating
tile (:func:`._kernels.shade`), the lights added up.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..asset import Scene
from ..raster import interpolate
from ..store import Store, read_conditions
from . import _kernels
from .local_frame import local_frame, to_local, unit


@dataclasses.dataclass(frozen=True)
class Shading:
    """What the samples need from the BTF (m = samples, L = lights).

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
        d, up = _kernels.interpolate_directions(scene.light_dirs[i], face, bary)
        lit = (1.0 - interpolate(scene.light_below[i], face, bary)) * up
        lights.append(d)
        scales.append(lit[:, None] * rad[i])
    return Shading(
        st=interpolate(scene.st, face, bary),
        view=_kernels.interpolate_directions(scene.view_dirs, face, bary)[0],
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
        vector = np.asarray(light.vector, dtype=np.float64)
        if light.kind == "distant":
            d = np.broadcast_to(vector, pos.shape)
            falloff = np.ones(pos.shape[0])
        else:
            to_light = vector - pos
            d2 = np.maximum(np.sum(to_light * to_light, axis=1), 1e-300)
            d = to_light / np.sqrt(d2)[:, None]
            falloff = 1.0 / d2
        local, up = _kernels.above_horizon(to_local(d, frame))
        lights.append(local)
        scales.append((up * falloff)[:, None] * rad[i])
    view = _kernels.above_horizon(to_local(unit(scene.camera.position - pos), frame))[0]
    return Shading(
        st=interpolate(scene.st, face, bary),
        view=view,
        light=np.stack(lights, axis=1),
        scale=np.stack(scales, axis=1),
    )


def shading_inputs(scene: Scene, face: np.ndarray, bary: np.ndarray, mode: str, channels: int):
    """The :class:`Shading` of samples on triangles ``face`` (m,) at ``bary`` (m, 3).

    ``mode`` "vertex": the directions interpolated from the asset's per-corner
    angles (a corner below the horizon fades the light over the triangle);
    "pixel": computed from the interpolated position, normal and tangent.
    """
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
    method : a built condition lookup (:func:`.conditions.build_interpolation`)
    st : (m, 2) tile coordinates; view : (m, 3), light : (m, L, 3) unit local vectors
    scale : (m, L, C) per-light factor (0 skips the light there)

    Returns
    -------
    values : (m, C) float32; conditions_read : int
    """
    idx, w = method.taps(view, light)
    scale = np.ascontiguousarray(scale, dtype=np.float64)
    used = np.flatnonzero(_kernels.used_rows(idx, w, scale, store.n))
    texels = read_conditions(store, used)
    row_of = np.zeros(store.n, np.int64)
    row_of[used] = np.arange(used.size)
    values = _kernels.shade(
        np.ascontiguousarray(st, dtype=np.float64),
        idx,
        w,
        scale,
        row_of,
        np.ascontiguousarray(texels, dtype=np.float32),
        np.ascontiguousarray(smap, dtype=np.int32),
    )
    return values, int(used.size)
