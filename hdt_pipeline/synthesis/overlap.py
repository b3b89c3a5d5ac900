"""Masked template search: the error of a partly known patch at every exemplar position.

``E[y, x] = sum_m M[m] ||T[m] - F[y + m]||^2`` over the patch window, for every
position where the patch fits inside the exemplar. Two ways to compute it, the
cheaper one picked per call from an operation count:

* direct: ``positions x known texels x K`` multiply-adds (numba kernel), best
  when few texels are known or the exemplar is small;
* FFT: ``sum M T^2 - 2 corr(M T, F) + corr(M, |F|^2)`` with the exemplar's
  spectra computed once, ``K + 1`` forward transforms of the template and one
  inverse per call, in single precision (the errors it ranks are sums of
  hundreds of O(1) terms; float32 rounding is far below their spread), by
  SciPy's pocketfft without the ``scipy.fft`` package (:mod:`._fft`).
"""

from __future__ import annotations

import math

import numpy as np

from . import _fft as fft
from ._kernels import combine_spectra, overlap_errors_direct

#: Relative cost of one FFT butterfly against one direct multiply-add (measured
#: roughly on this kernel pair; only the crossover point depends on it).
FFT_COST = 4.0


class OverlapSearch:
    """Error search of ``(P, P)`` templates against one exemplar.

    Parameters
    ----------
    feats : (H, W, K) float32 exemplar features
    patch : int, the template side P (<= min(H, W))
    """

    def __init__(self, feats: np.ndarray, patch: int) -> None:
        self.feats = np.ascontiguousarray(feats, dtype=np.float32)
        self.h, self.w, self.k = self.feats.shape
        self.patch = patch
        self.ny = self.h - patch + 1
        self.nx = self.w - patch + 1
        self._spectra: tuple[np.ndarray, np.ndarray] | None = None
        self._buffers: tuple[np.ndarray, ...] | None = None

    def _exemplar_spectra(self) -> tuple[np.ndarray, np.ndarray]:
        if self._spectra is None:
            f = np.ascontiguousarray(np.moveaxis(self.feats, 2, 0))
            self._spectra = (fft.rfft2(f), fft.rfft2(np.sum(f * f, axis=0)))
        return self._spectra

    def use_fft(self, known: int) -> bool:
        """True when the FFT path is cheaper for a template with ``known`` texels."""
        direct = self.ny * self.nx * known * self.k
        n = self.h * self.w
        return FFT_COST * (self.k + 2) * n * math.log2(max(n, 2)) < direct

    def errors(self, template: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Masked SSD at every position.

        Parameters
        ----------
        template : (P, P, K) float32, the patch window's current features
        mask : (P, P) bool, the texels of the window already known

        Returns
        -------
        (H - P + 1, W - P + 1) float64, >= 0.
        """
        known = int(mask.sum())
        if self.use_fft(known):
            return self._errors_fft(template, mask)
        offsets = np.argwhere(mask).astype(np.int32)
        values = np.ascontiguousarray(template[mask], dtype=np.float32)
        return overlap_errors_direct(self.feats, values, offsets, self.ny, self.nx)

    def _template_buffers(self) -> tuple[np.ndarray, ...]:
        """Work arrays of the template transforms, zero outside the template: allocated once.

        rows_in (K + 1, P, W) float32, rows (K + 1, P, Wf) complex64, cols_in and
        s_hat (K + 1, H, Wf) complex64 (``Wf = W // 2 + 1``). Each call writes the
        same texels (the template's) into the inputs, so their zero padding stays.
        """
        if self._buffers is None:
            n, p, wf = self.k + 1, self.patch, self.w // 2 + 1
            self._buffers = (
                np.zeros((n, p, self.w), np.float32),
                np.empty((n, p, wf), np.complex64),
                np.zeros((n, self.h, wf), np.complex64),
                np.empty((n, self.h, wf), np.complex64),
            )
        return self._buffers

    def _errors_fft(self, template: np.ndarray, mask: np.ndarray) -> np.ndarray:
        p = self.patch
        f_hat, q_hat = self._exemplar_spectra()
        rows_in, rows, cols_in, s_hat = self._template_buffers()
        m = mask.astype(np.float32)
        t = template.astype(np.float32) * m[:, :, None]
        rows_in[: self.k, :, :p] = np.moveaxis(t, 2, 0)
        rows_in[self.k, :, :p] = m
        # 2D transform of the zero-padded template: rows first, on the P rows
        # that are not zero, then columns over the full height.
        fft.rfft(rows_in, n=self.w, axis=2, out=rows)
        cols_in[:, :p] = rows
        fft.fft(cols_in, n=self.h, axis=1, out=s_hat)
        # correlation = inverse FFT of conj(template spectrum) x exemplar spectrum
        e_hat = combine_spectra(s_hat, f_hat, q_hat)
        e = fft.irfft2(e_hat, s=(self.h, self.w))[: self.ny, : self.nx].astype(np.float64)
        return np.maximum(e + float(np.sum(t.astype(np.float64) ** 2)), 0.0)
