"""The Bonn UBO2014 colour models: what a DFMF file's channels hold, both ways.

Colour model 0 stores the channels as they are. Colour model 11
(``Ylog_UdivY_VdivY`` in btflib) stores, per texel and condition, from linear
RGB: ``YUV = RGB_TO_YUV @ RGB``, then ``c0 = log(Y + eps)``, ``c1 = U / (Y + eps)``,
``c2 = V / (Y + eps)`` (``eps`` = :data:`DRR_EPS`); decoding is ``Y = exp(c0) - eps``,
``U = c1 (Y + eps)``, ``V = c2 (Y + eps)``, ``RGB = YUV_TO_RGB @ YUV`` (no clamping),
as btflib's decoder does. Luminance below zero (possible in a wide-gamut working
space) is clipped to 0 before the log, so such a texel does not round-trip exactly.

The FMF1 dynamic-range reduction stores every channel as ``log(x + eps)`` and
decodes ``exp(.) - eps`` (btflib's ``restore_dynamic_range.m``, ``btf.hh``'s
``BTFFetchSpectrum``); values below zero are clipped to 0 before the log too.
"""

from __future__ import annotations

import numpy as np

#: Epsilon of the Bonn log encodings (``drr_eps`` in btflib).
DRR_EPS = 1e-5
#: YUV -> RGB matrix of the Bonn colour models (rows: R, G, B).
YUV_TO_RGB = np.array(
    [[1.0, 0.0, 1.13983], [1.0, -0.39465, -0.5806], [1.0, 2.03211, 0.0]], dtype=np.float32
)
#: Its inverse (float64), RGB -> YUV.
RGB_TO_YUV = np.linalg.inv(YUV_TO_RGB.astype(np.float64))
#: ``--color-model`` name -> the DFMF header's colour model number.
COLOR_MODEL_NUMBERS = {"rgb": 0, "logluv": 11}


def encode_logluv(rgb: np.ndarray) -> np.ndarray:
    """Linear RGB -> colour model 11's channels.

    Parameters
    ----------
    rgb : (..., 3) float, linear RGB

    Returns
    -------
    (..., 3) float32: log(Y + eps), U / (Y + eps), V / (Y + eps)
    """
    yuv = np.asarray(rgb, dtype=np.float64) @ RGB_TO_YUV.T
    scale = np.maximum(yuv[..., 0], 0.0) + DRR_EPS
    out = np.empty(yuv.shape, np.float32)
    out[..., 0] = np.log(scale)
    out[..., 1] = yuv[..., 1] / scale
    out[..., 2] = yuv[..., 2] / scale
    return out


def decode_logluv(raw: np.ndarray) -> np.ndarray:
    """Colour model 11's channels -> linear RGB, in place.

    Parameters
    ----------
    raw : (..., 3) float32, written with the decoded RGB (and returned)
    """
    y = np.exp(raw[..., 0]) - np.float32(DRR_EPS)
    scale = y + np.float32(DRR_EPS)
    raw[..., 0] = y
    raw[..., 1] *= scale
    raw[..., 2] *= scale
    raw[...] = raw @ YUV_TO_RGB.T
    return raw


def reduce_dynamic_range(values: np.ndarray) -> np.ndarray:
    """Linear values -> the FMF1 dynamic-range reduction's ``log(max(x, 0) + eps)``.

    Parameters
    ----------
    values : (...) float, linear

    Returns
    -------
    (...) float32
    """
    x = np.maximum(np.asarray(values, dtype=np.float64), 0.0) + DRR_EPS
    return np.log(x).astype(np.float32)


def restore_dynamic_range(raw: np.ndarray) -> np.ndarray:
    """``exp(raw) - eps``, in place (the inverse of :func:`reduce_dynamic_range`).

    Parameters
    ----------
    raw : (...) float32, written with the linear values (and returned)
    """
    np.exp(raw, out=raw)
    raw -= np.float32(DRR_EPS)
    return raw
