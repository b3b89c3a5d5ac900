"""A perceptual texture statistic with no learned weights: sliced Wasserstein over Gabor responses.

Texture perception follows the joint statistics of multi-scale oriented
filter responses (Portilla & Simoncelli; Heeger & Bergen matched their
histograms). This statistic compares the *distributions* of such responses in
the exemplar and in the tile, not their positions, so it neither rewards
copying the exemplar whole nor punishes placing its features elsewhere:

1. the texel values are reduced to their :data:`COMPONENTS` leading principal
   components (of the exemplar; the tile is projected on the same axes);
2. at each of the :data:`WAVELENGTHS`, the leading component is filtered by
   :data:`ORIENTATIONS` complex Gabor filters; every texel gets the vector of
   its components and of the response magnitudes at that scale;
3. the exemplar's and the tile's vectors at each scale are compared by the
   sliced Wasserstein distance (:func:`sliced_wasserstein`: the squared
   differences of their quantiles along :data:`PROJECTIONS` seeded random
   directions), relative to the variance of the exemplar's vectors;
4. the statistic is the mean over the scales: 0 when the distributions agree,
   about 1 or more for an unrelated texture.

Responses are taken with mirrored borders and only where the filter lies
inside the image (the exemplar and the tile alike), so that borders weigh in
neither.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from ..threads import on_one_blas_thread
from .features import pca_basis

#: Principal components of the texel values compared (colour, or the leading BTF components).
COMPONENTS = 3
#: Gabor wavelengths in texels (the envelope's sigma is half the wavelength).
WAVELENGTHS = (4.0, 8.0, 16.0)
#: Orientations of the Gabor filters at each wavelength, evenly over 180 degrees.
ORIENTATIONS = 4
#: Random directions of the sliced Wasserstein distance.
PROJECTIONS = 32
#: Quantiles the sorted projections are compared at.
QUANTILES = 256
#: Seed of the projection directions (fixed: every tile is compared along the same ones).
PROJECTION_SEED = 0


def gabor_kernels(wavelength: float, orientations: int = ORIENTATIONS) -> list[np.ndarray]:
    """Zero-mean complex Gabor kernels at one wavelength: each (n, n) complex128, n odd.

    The envelope is Gaussian with sigma = wavelength / 2, truncated at 2.5 sigma;
    the kernels are normalised to unit L1 norm of their envelope.
    """
    sigma = 0.5 * wavelength
    half = int(np.ceil(2.5 * sigma))
    yy, xx = np.mgrid[-half : half + 1, -half : half + 1].astype(np.float64)
    env = np.exp(-(yy**2 + xx**2) / (2.0 * sigma**2))
    env /= env.sum()
    out = []
    for k in range(orientations):
        theta = np.pi * k / orientations
        phase = 2.0 * np.pi * (xx * np.cos(theta) + yy * np.sin(theta)) / wavelength
        g = env * np.exp(1j * phase)
        out.append(g - env * (g.sum() / env.sum()))  # no response to a constant
    return out


def scale_vectors(components: np.ndarray, wavelength: float) -> np.ndarray:
    """Per-texel vectors at one scale: components and Gabor magnitudes of the leading one.

    Parameters
    ----------
    components : (h, w, c) float64
    wavelength : float

    Returns
    -------
    (n, c + ORIENTATIONS) float64, one row per texel whose filter window lies
    inside the image (all texels if the image is smaller than the window).
    """
    h, w = components.shape[:2]
    kernels = gabor_kernels(wavelength)
    half = kernels[0].shape[0] // 2
    if min(h, w) <= 2 * half:
        half = 0
    lead = components[:, :, 0]
    mags = [np.abs(signal.fftconvolve(lead, k, mode="same")) for k in kernels]
    stack = np.concatenate([components, np.stack(mags, axis=-1)], axis=-1)
    inner = stack[half : h - half, half : w - half] if half else stack
    return inner.reshape(-1, stack.shape[-1])


@on_one_blas_thread
def sliced_wasserstein(a: np.ndarray, b: np.ndarray, directions: np.ndarray) -> float:
    """Mean squared quantile difference of two point sets along unit directions.

    Parameters
    ----------
    a : (n, d) float, b : (m, d) float
    directions : (d, p) float, unit columns

    Returns
    -------
    float >= 0: the squared sliced 2-Wasserstein distance, estimated at
    :data:`QUANTILES` quantiles.
    """
    qs = (np.arange(QUANTILES) + 0.5) / QUANTILES
    pa = quantiles(a @ directions, qs)
    pb = quantiles(b @ directions, qs)
    return float(np.mean((pa - pb) ** 2))


def quantiles(x: np.ndarray, qs: np.ndarray) -> np.ndarray:
    """``np.quantile(x, qs, axis=0)`` (its default, linear interpolation), bit for bit,
    from one sort of each column: about 3x faster for the 256 quantiles of a tile's
    262,144 projections, where ``np.quantile`` partitions around every one of them.

    x : (n, d) float64, n >= 1; qs : (m,) float64 in [0, 1]. Returns (m, d) float64.
    """
    s = np.sort(x, axis=0)
    n = s.shape[0]
    h = (n - 1) * qs
    below = np.floor(h)
    t = (h - below)[:, None]
    below = below.astype(np.int64)
    a, b = s[below], s[np.minimum(below + 1, n - 1)]
    # numpy's lerp: from the lower value below a half, from the upper one above
    d = b - a
    out = a + d * t
    np.subtract(b, d * (1 - t), out=out, where=t >= 0.5)
    return out


def _directions(d: int) -> np.ndarray:
    rng = np.random.default_rng(PROJECTION_SEED)
    v = rng.standard_normal((d, PROJECTIONS))
    return v / np.linalg.norm(v, axis=0, keepdims=True)


@on_one_blas_thread
def perceptual_distance(exemplar: np.ndarray, tile: np.ndarray) -> float:
    """The statistic of the module docstring: 0 = the same texture statistics.

    Parameters
    ----------
    exemplar : (H, W, D) float texel values (or vectors over conditions)
    tile : (Ho, Wo, D) float, the same channels

    Returns
    -------
    float >= 0.
    """
    d = exemplar.shape[-1]
    flat = exemplar.reshape(-1, d).astype(np.float64)
    mean, axes, _ = pca_basis(flat, COMPONENTS)
    ex = ((flat - mean) @ axes).reshape(*exemplar.shape[:2], -1)
    t = ((tile.reshape(-1, d).astype(np.float64) - mean) @ axes).reshape(*tile.shape[:2], -1)
    out = []
    for wavelength in WAVELENGTHS:
        va, vb = scale_vectors(ex, wavelength), scale_vectors(t, wavelength)
        var = float(np.sum(np.var(va, axis=0)))
        if var <= 0:
            out.append(0.0 if np.allclose(va[0], vb) else 1.0)
            continue
        # scale every dimension to unit exemplar variance, so that the directions weigh them alike
        std = np.sqrt(np.maximum(np.var(va, axis=0), 1e-6 * var))
        sw = sliced_wasserstein(va / std, vb / std, _directions(va.shape[1]))
        out.append(sw / 2.0)
    return float(np.mean(out))
