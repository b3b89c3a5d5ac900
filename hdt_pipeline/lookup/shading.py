"""BTF values at samples of an asset's surface: the estimate the renderer draws per
pixel and the bake per texel (the same code, so the two agree to the last bit).

A sample is a triangle and barycentrics on it (from :mod:`hdt_pipeline.raster`).
:func:`shading_inputs` gives its tile coordinates, the local view and light
vectors and each light's irradiance; :func:`evaluate` looks the BTF up there:
condition taps and weights (:mod:`.conditions`), then the texels of *only* the
conditions used, through the synthesis source map, bilinear over the repeating
tile (:func:`._kernels.shade`), the lights added up.

The cosine is factored out of the interpolation: captures hold
``cos(theta_light)``, which blends badly (linear weights undershoot the curve),
so every tap is divided by its own light cosine
(:func:`.gains.tap_gains`, with its horizon guard), the blend clamped at 0
and multiplied by the exact cosine of the query light (its local ``z``), in every
interpolation mode. A query on a stored condition still reads that condition
back (the two cosines cancel).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..asset import Scene
from ..halfbits import kernel_view, texel_dtype
from ..raster import interpolate
from ..store import Store, read_conditions
from . import _kernels
from .gains import tap_gains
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


def _falloff(light, pos: np.ndarray) -> np.ndarray:
    """(m,) irradiance factor of ``light`` at points (m, 3): 1, or 1 / d^2 for a sphere."""
    if light.kind == "distant":
        return np.ones(pos.shape[0])
    to_light = np.asarray(light.vector, dtype=np.float64) - pos
    return 1.0 / np.maximum(np.sum(to_light * to_light, axis=1), 1e-300)


def _vertex_shading(scene: Scene, face, bary, channels: int) -> Shading:
    corners = (scene.st, scene.view_dirs, scene.light_dirs, scene.light_below)
    st, view, light, scale = _kernels.vertex_shading(
        *(np.ascontiguousarray(a, dtype=np.float64) for a in corners),
        np.ascontiguousarray(_radiance(scene, channels), dtype=np.float64),
        np.ascontiguousarray(face, dtype=np.int32),
        np.ascontiguousarray(bary, dtype=np.float64),
    )
    # the positions only for a light that falls off (a distant one's factor is 1)
    near = [i for i, light_i in enumerate(scene.lights) if light_i.kind != "distant"]
    pos = interpolate(scene.points, face, bary) if near else None
    for i in near:
        scale[:, i] *= _falloff(scene.lights[i], pos)[:, None]
    return Shading(st=st, view=view, light=light, scale=scale)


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
        d = np.broadcast_to(vector, pos.shape) if light.kind == "distant" else unit(vector - pos)
        local, up = _kernels.above_horizon(to_local(d, frame))
        lights.append(local)
        scales.append((up * _falloff(light, pos))[:, None] * rad[i])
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
    "pixel": computed from the interpolated position, normal and tangent. In both
    a sphere light falls off as ``1 / d^2`` from the interpolated position.
    """
    return (_vertex_shading if mode == "vertex" else _pixel_shading)(scene, face, bary, channels)


def kernels(interp: str, angles: str) -> tuple:
    """The kernels a render's shading calls with interpolation ``interp`` and ``angles``
    mode (for :func:`~hdt_pipeline.jit.load_cached`; a kernel left out loads at its
    first call)."""
    own = (
        _kernels.vertex_shading if angles == "vertex" else _kernels.above_horizon,
        _kernels.share_directions,
        _kernels.put_gained,
    )
    if interp == "cubic":
        from . import _relative

        return (
            *own,
            _kernels.ring_taps,
            _relative.view_rings,
            _relative.used_rows,
            _relative.shade,
        )
    located = {"cubic-absolute": (_kernels.ring_taps,), "barycentric": (_kernels.locate,)}
    return (*own, *located.get(interp, ()), _kernels.used_rows, _kernels.shade)


def evaluate(
    store: Store,
    smap: np.ndarray,
    method,
    st: np.ndarray,
    view: np.ndarray,
    light: np.ndarray,
    scale: np.ndarray,
) -> tuple[np.ndarray, int]:
    """BTF values of queries and the number of conditions read (:func:`evaluate_rows`)."""
    values, used = evaluate_rows(store, smap, method, st, view, light, scale)
    return values, int(used.size)


#: Spare rows a :class:`Texels` of a frame keeps when it grows, as a fraction of the rows it
#: holds: a frame's later bands need a few conditions more, which then fit without a copy.
SPARE_ROWS = 0.5


class Texels:
    """The conditions read so far for one frame, gained and texel-major, kept across lookups.

    A frame's bands of rows (the renderer's, :mod:`hdt_pipeline.render.render`) use nearly the
    same conditions: each is read from the store and rearranged once, the first time a band
    needs it. The row order of :attr:`texels` is the order rows were first
    needed; the shading kernel addresses rows through :meth:`rows_for`, so the
    values do not depend on it.

    Parameters
    ----------
    store : the store the rows are read from
    spare : when the rows outgrow :attr:`texels`, room for this fraction more is made
        (never more than the store's conditions), so that later reads need no copy
    """

    def __init__(self, store: Store, spare: float = SPARE_ROWS) -> None:
        self.store = store
        self.spare = spare
        self.rows = np.empty(0, np.int64)
        h, w, c = store.shape
        #: (H, W, K, C) float32: slot ``i < rows.size`` holds row ``rows[i]`` times its tap
        #: gain; the slots past them are spare (unset)
        self.texels = np.empty((h, w, 0, c), np.float32)

    def _make_room(self, k: int) -> None:
        """Make :attr:`texels` hold at least ``k`` slots, keeping the rows held."""
        if k <= self.texels.shape[2]:
            return
        h, w, _, c = self.texels.shape
        k = min(max(k, int(np.ceil(k * (1.0 + self.spare)))), self.store.n)
        grown = np.empty((h, w, k, c), np.float32)
        grown[:, :, : self.rows.size] = self.texels[:, :, : self.rows.size]
        self.texels = grown

    @property
    def held(self) -> np.ndarray:
        """(n,) bool: the store's rows held."""
        mask = np.zeros(self.store.n, bool)
        mask[self.rows] = True
        return mask

    def rows_for(self, used: np.ndarray) -> np.ndarray:
        """Read the rows of ``used`` (ascending int64) not held yet; (n,) int64 row -> texel row."""
        missing = np.setdiff1d(used, self.rows, assume_unique=True)
        if missing.size:
            held = self.rows.size
            self._make_room(held + missing.size)
            gains = tap_gains(self.store.conditions[missing]).astype(np.float32)
            raw = read_conditions(self.store, missing, texel_dtype(self.store.dtype))
            _kernels.put_gained(self.texels, kernel_view(raw), gains, held)
            self.rows = np.concatenate((self.rows, missing))
        row_of = np.zeros(self.store.n, np.int64)
        row_of[self.rows] = np.arange(self.rows.size)
        return row_of


#: The samples of one pixel, or of a block of pixels, share their angular taps when each
#: of their view and light directions is within this angle (radians) of their mean direction.
SHARE_ANGLE = float(np.radians(0.5))


def shared_directions(
    view: np.ndarray, light: np.ndarray, start: np.ndarray, blocks: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The directions the samples of each group share (one pixel's samples, say).

    A group of several samples takes the normalised mean of their view directions
    and of each light's, if every sample's direction is within :data:`SHARE_ANGLE`
    of it; otherwise each of its samples is a group of its own. A group of one
    sample keeps that sample's directions as they are (bit for bit). ``blocks``
    gathers groups (a block of pixels): a block's samples are first tried as one
    group, and only where they may not share is each of its groups tried alone.

    Parameters
    ----------
    view : (m, 3), light : (m, L, 3) float64 unit local vectors of the samples
    start : (G + 1,) int64 ascending, the samples of group g are ``start[g]:start[g + 1]``
    blocks : (B + 1,) int64 ascending, the groups of block b are ``blocks[b]:blocks[b + 1]``
        (``blocks[-1] == G``); None: every group a block of its own

    Returns
    -------
    start : (G' + 1,) int64 the groups after splitting; view : (G', 3), light : (G', L, 3)
    """
    n_groups = start.size - 1
    if blocks is None:
        if n_groups == view.shape[0]:  # every sample alone
            return start, view, light
        blocks = np.arange(n_groups + 1, dtype=np.int64)
    bounds, g_view, g_lights = _kernels.share_directions(
        np.ascontiguousarray(view, dtype=np.float64),
        np.ascontiguousarray(np.moveaxis(light, 1, 0), dtype=np.float64),
        np.ascontiguousarray(start, dtype=np.int64),
        np.ascontiguousarray(blocks, dtype=np.int64),
        float(np.cos(SHARE_ANGLE)),
    )
    return bounds, g_view, np.ascontiguousarray(np.moveaxis(g_lights, 0, 1))


def evaluate_rows(
    store: Store,
    smap: np.ndarray,
    method,
    st: np.ndarray,
    view: np.ndarray,
    light: np.ndarray,
    scale: np.ndarray,
    texels: Texels | None = None,
    start: np.ndarray | None = None,
    blocks: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """BTF values of queries, reading only the conditions they use.

    Parameters
    ----------
    store, smap : the store and the tile's source map (Ho, Wo, 2) int32
    method : a built condition lookup (:func:`.conditions.build_interpolation`)
    st : (m, 2) tile coordinates; view : (m, 3), light : (m, L, 3) unit local vectors
    scale : (m, L, C) per-light irradiance factor (0 skips the light there); the
        query light's cosine is applied here
    texels : the conditions already read for this frame (:class:`Texels`, extended
        here); None reads those of this call only. The lookup may skip taps whose rows
        it holds already (:meth:`Texels.held`)
    start : (G + 1,) int64 groups of queries that may share their condition taps
        (the samples of a pixel, :func:`shared_directions`); None: every query alone
    blocks : (B + 1,) int64 blocks of those groups that may share their taps as one
        (a block of pixels, :func:`shared_directions`); None: each group alone

    Returns
    -------
    values : (m, C) float32; used : (k,) int64 the condition rows used, ascending, but
        for rows ``texels`` held already, which may be left out (a frame's union over its
        calls is every row used)
    """
    m = st.shape[0]
    start = np.arange(m + 1, dtype=np.int64) if start is None else start
    start, g_view, g_light = shared_directions(view, light, start, blocks)
    taps = method.factored(g_view, g_light)
    # the exact cosine of each query light (its local z), the taps' own divided out
    scale = np.ascontiguousarray(scale * np.asarray(light)[..., 2:3], dtype=np.float64)
    lit = scale if start.size == m + 1 else np.add.reduceat(np.abs(scale), start[:-1], axis=0)
    texels = Texels(store, spare=0.0) if texels is None else texels
    used = np.flatnonzero(taps.used_rows(lit, texels.held))
    row_of = texels.rows_for(used)
    values = taps.shade(
        np.ascontiguousarray(st, dtype=np.float64),
        start,
        row_of,  # the texel row of every condition (those of unread rows: unused)
        scale,
        texels.texels,
        np.ascontiguousarray(smap, dtype=np.int32),
    )
    return values, used
