"""Lazy reader of UBO2014 ``.btf`` files (DFMF, FMF0, FMF1), memory-mapped.

A texel ``p`` under a condition ``r`` is, per channel ``c``, the K-term dot
product ``U_c[r] . SxV_c[p]`` of the file's factor planes (FMF: ``U_c`` is every
``n_channels``-th row of the one U from ``c``, and ``SxV_c`` the shared S*V; a
transposed FMF file, texels in U, swaps the two planes' roles); nothing is decoded
but the rows a request touches (one condition: one row of U and all of S*V;
a block of texels: those rows of S*V and all of U).

Conditions and the angle convention
-----------------------------------
The file stores a view table and one light table as (inclination from the
normal, azimuth) radians; the azimuth of the Bonn tools runs in (-pi, pi]
(``btflib/create_ubo_dome1_sampling.m``). U's rows are view-major:
file row ``r = v * n_lights + l`` (``sub2ind([nL, nV], l, v)`` in btflib,
``view * LightCount + light`` in ``btf.hh``). :attr:`BtfReader.conditions` keeps
that order: row ``r`` is ``(theta_view, phi_view, theta_light, phi_light)`` of
view ``v`` and light ``l``, theta = the stored inclination, phi = the stored
azimuth wrapped into [0, 2 pi) and 0 at the pole. When every direction lies
within 1e-5 rad of a named direction set of :mod:`hdt_pipeline.grids` (a real
UBO2014 file: ``ubo151``), the set's exact values are used and
:attr:`grid_name` names it; the rows are then those of ``grids.grid(name)``.

Texels: S*V row ``y * width + x``, ``y = 0`` the first (top) image row, as
btflib's ``decode_dfmf_texture.m`` builds its images (``btf.hh`` flips the rows
to a bottom-up origin after loading); the toolkit's row 0 is the top row too.
The local frame's x axis is taken as the texture's u axis (columns, rightwards).

Values
------
Decoded as btflib does: colour model 11 (``Ylog_UdivY_VdivY``) by
:func:`~.color_models.decode_logluv`; then, if the dynamic range was reduced
(FMF1), ``x = exp(x) - 1e-5``. The toolkit's values include cos(theta_light):
when the file's cosine flag is 0 the decoded values are multiplied by it.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .. import grids
from ..errors import FormatError
from ..threads import on_one_blas_thread, one_blas_thread
from ._kernels import HALF_TABLE, dot_half_rows, dot_rows
from .color_models import decode_logluv, restore_dynamic_range
from .ubo2014_layout import (
    COLOR_MODEL_RGB,
    COLOR_MODEL_YLOG_UV_DIV_Y,
    BtfHeader,
    Planes,
    parse_header,
)

#: Up to this many conditions a read runs the fused kernels; more decode S*V once and use BLAS.
_KERNEL_ROWS = 4
#: Angular tolerance (radians) for recognising a named direction set.
_SNAP_TOL = 1e-5


def _wrap_directions(table: np.ndarray) -> np.ndarray:
    """(n, 2) (inclination, azimuth) as stored -> (theta, phi) in the toolkit's convention."""
    theta = np.asarray(table[:, 0], dtype=np.float64).copy()
    theta[np.abs(theta) < 1e-7] = 0.0
    phi = np.where(theta == 0.0, 0.0, grids.wrap_phi(table[:, 1]))
    return np.stack([theta, phi], axis=1)


def _snap(views: np.ndarray, lights: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """Replace both tables by a named direction set's exact values when they lie on one."""
    both = np.concatenate([views, lights])
    for name in grids.DIRECTION_SETS:
        ref = grids.directions(name)
        ang, idx = grids.HemisphereIndex.build(ref).query(both, 1)
        if np.all(ang[:, 0] < _SNAP_TOL):
            snapped = ref[idx[:, 0]]
            return snapped[: views.shape[0]], snapped[views.shape[0] :], name
    return views, lights, ""


@dataclasses.dataclass(frozen=True)
class _Channel:
    """One channel's factor planes as memory-mapped views."""

    u: np.ndarray  # (n_conditions, K) file dtype (strided view for FMF)
    sxv: np.ndarray  # (texels, K) file dtype
    half: bool


class BtfReader:
    """A UBO2014 ``.btf`` file opened lazily (``with BtfReader(path) as btf: ...``).

    Attributes
    ----------
    path : str
    header : :class:`~.ubo2014_layout.BtfHeader`
    conditions : (n, 4) float64, read-only; row ``r`` is file row ``r`` (see the module)
    grid_name : the named direction set the tables lie on ("" if none)
    height, width, n_channels : texture size and channels
    components : per-channel component counts
    """

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        p = Path(path)
        if not p.is_file():
            raise FormatError(self.path, "file not found")
        if p.stat().st_size == 0:
            raise FormatError(self.path, "empty file: expected a UBO2014 .btf", field="signature")
        self._raw = np.memmap(p, dtype=np.uint8, mode="r")
        self.header: BtfHeader = parse_header(self._raw, self.path)
        h = self.header
        self.height, self.width, self.n_channels = h.height, h.width, h.n_channels
        self._channels = self._map_channels()
        self.components = tuple(int(ch.u.shape[1]) for ch in self._channels)
        views, lights, self.grid_name = _snap(_wrap_directions(h.views), _wrap_directions(h.lights))
        vi = np.repeat(np.arange(h.n_views), h.n_lights)
        li = np.tile(np.arange(h.n_lights), h.n_views)
        self.conditions = np.concatenate([views[vi], lights[li]], axis=1)
        self.conditions.setflags(write=False)
        self._cos_light = np.cos(self.conditions[:, 2]).astype(np.float32)

    # ------------------------------------------------------------------ planes
    def _plane(self, planes: Planes, offset: int, rows: int) -> np.ndarray:
        n = rows * planes.components * planes.scalar_size
        view_dtype = np.dtype("<u2") if planes.scalar_size == 2 else planes.dtype
        flat = self._raw[offset : offset + n].view(view_dtype)
        return np.asarray(flat).reshape(rows, planes.components)

    def _map_channels(self) -> tuple[_Channel, ...]:
        h = self.header
        out = []
        if h.layout == "DFMF":
            for pl in h.planes:
                u = self._plane(pl, pl.u_offset, pl.rows)
                sxv = self._plane(pl, pl.sxv_offset, pl.cols)
                out.append(_Channel(u=u, sxv=sxv, half=pl.scalar_size == 2))
        else:
            # one factorization; the channels interleaved in the rows of U
            (pl,) = h.planes
            u = self._plane(pl, pl.u_offset, pl.rows).reshape(-1, h.n_channels, pl.components)
            sxv = self._plane(pl, pl.sxv_offset, pl.cols)
            for c in range(h.n_channels):
                cond, texel = (sxv, u[:, c, :]) if h.fmf_transposed else (u[:, c, :], sxv)
                out.append(_Channel(u=cond, sxv=texel, half=pl.scalar_size == 2))
        return tuple(out)

    def factors(self, channel: int) -> tuple[np.ndarray, np.ndarray]:
        """Channel ``channel``'s (U, S*V) as float32 copies: ((n, K), (width * height, K))."""
        ch = self._channels[channel]
        return _decode(ch.u, ch.half), _decode(ch.sxv, ch.half)

    @property
    def linear(self) -> bool:
        """True when the decoded values are linear in the factors (colour model 0, no
        dynamic-range reduction): then resampling S*V resamples every condition."""
        h = self.header
        return h.color_model == COLOR_MODEL_RGB and not h.dynamic_range_reduction

    def resampled(
        self,
        height: int,
        width: int,
        resize: Callable[[np.ndarray, tuple[int, int]], np.ndarray],
    ) -> BtfReader:
        """A reader of the same file whose conditions come out at (height, width).

        Every channel's S*V plane, as a (H, W, K) float32 image, goes through
        ``resize(image, (height, width)) -> (height, width, K)`` once; a linear
        resampling filter then gives exactly (up to rounding) the resampled
        conditions, at a tenth of the cost per condition for 400 -> 128 px.

        Raises
        ------
        FormatError : the file's decode is not linear (:attr:`linear`).
        """
        if not self.linear:
            raise FormatError(
                self.path,
                "resampling in the factors needs colour model 0 without dynamic-range reduction",
                field="color_model",
            )
        out = copy.copy(self)
        planes = {}
        channels = []
        for ch in self._channels:
            key = id(ch.sxv)  # FMF channels share one S*V plane
            if key not in planes:
                img = _decode(ch.sxv, ch.half).reshape(self.height, self.width, -1)
                planes[key] = np.ascontiguousarray(
                    resize(img, (height, width)), dtype=np.float32
                ).reshape(height * width, -1)
            # both planes in float32 now (U is small: conditions x K)
            channels.append(_Channel(u=_decode(ch.u, ch.half), sxv=planes[key], half=False))
        out._channels = tuple(channels)
        out.height, out.width = height, width
        return out

    # ------------------------------------------------------------------ reads
    def _index(self, index) -> np.ndarray:
        idx = np.atleast_1d(np.asarray(index, dtype=np.int64))
        n = self.header.n_conditions
        if idx.ndim != 1 or (idx.size and (idx.min() < -n or idx.max() >= n)):
            raise FormatError(
                self.path, f"condition index out of range 0..{n - 1}", field="condition"
            )
        return np.where(idx < 0, idx + n, idx)

    def read_conditions(self, index) -> np.ndarray:
        """Conditions ``index`` (int or sequence of file rows), decoded.

        A few rows go through the serial kernels, more through one BLAS product (on
        one BLAS thread: the limit costs about 1 ms, a tenth of a one-condition read,
        so only the product pays it).

        Returns
        -------
        (b, height, width, n_channels) float32, row 0 the top row.
        """
        idx = self._index(index)
        p = self.width * self.height
        raw = np.empty((idx.size, p, self.n_channels), np.float32)
        for c, ch in enumerate(self._channels):
            w = _decode(ch.u[idx], ch.half)
            if idx.size <= _KERNEL_ROWS:
                out = np.empty((idx.size, p), np.float32)
                if ch.half:
                    dot_half_rows(ch.sxv, HALF_TABLE, w, out)
                else:
                    dot_rows(ch.sxv, w, out)
                raw[:, :, c] = out
            else:
                with one_blas_thread():
                    raw[:, :, c] = w @ _decode(ch.sxv, ch.half).T
        out = self._decode_values(raw, idx)
        return out.reshape(idx.size, self.height, self.width, self.n_channels)

    def read_condition(self, index: int) -> np.ndarray:
        """One condition, (height, width, n_channels) float32."""
        return self.read_conditions([index])[0]

    @on_one_blas_thread
    def read_texels(self, rows: slice, cols: slice, conditions=None) -> np.ndarray:
        """A block of texels under many conditions, decoding only those S*V rows.

        Parameters
        ----------
        rows, cols : slices of the image (row 0 the top row)
        conditions : file rows (default: all)

        Returns
        -------
        (m, h, w, n_channels) float32
        """
        every = conditions is None
        idx = np.arange(self.header.n_conditions) if every else self._index(conditions)
        ys = np.arange(self.height)[rows]
        xs = np.arange(self.width)[cols]
        texel = (ys[:, None] * self.width + xs[None, :]).ravel()
        raw = np.empty((idx.size, texel.size, self.n_channels), np.float32)
        for c, ch in enumerate(self._channels):
            sxv = ch.sxv.reshape(self.height, self.width, -1)[rows, cols].reshape(texel.size, -1)
            u = ch.u if every else ch.u[idx]
            raw[:, :, c] = _decode(u, ch.half) @ _decode(sxv, ch.half).T
        out = self._decode_values(raw, idx)
        return out.reshape(idx.size, ys.size, xs.size, self.n_channels)

    def _decode_values(self, raw: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Colour model, dynamic range and cosine of (b, P, C) dot products, in place."""
        h = self.header
        if h.color_model == COLOR_MODEL_YLOG_UV_DIV_Y:
            decode_logluv(raw)
        if h.dynamic_range_reduction:
            restore_dynamic_range(raw)
        if not h.cosine_flag:
            raw *= self._cos_light[idx][:, None, None]
        return raw

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Drop the memory maps (the OS unmaps the file once no array refers to it)."""
        self._channels = ()
        self._raw = None

    def __enter__(self) -> BtfReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _decode(a: np.ndarray, half: bool) -> np.ndarray:
    """Scalars as stored (half as uint16 bits) -> a float32 C-contiguous copy."""
    if half:
        return np.ascontiguousarray(a).view(np.float16).astype(np.float32)
    return np.ascontiguousarray(a, dtype=np.float32)
