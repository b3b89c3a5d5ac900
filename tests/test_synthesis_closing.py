"""The seam closing that ends the polish: its red-black sweep against a plain loop, its
independence of the thread count, and what it buys on a real photograph."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from test_synthesis_real_photographs import photo_rgb

from hdt_pipeline.synthesis import SynthesisParams
from hdt_pipeline.synthesis import polish as polish_module
from hdt_pipeline.synthesis._closing_kernels import close_seams
from hdt_pipeline.synthesis.features import normalise
from hdt_pipeline.synthesis.metrics import seam_error
from hdt_pipeline.synthesis.synthesize import run_method

STEPS = ((-1, 0), (1, 0), (0, -1), (0, 1))


def _edge(vals, smap, p, q, e):
    """Seam cost of the edge from output texel p to q = p + e (a plain transcription)."""
    (h, w), a, b = vals.shape[:2], smap[p], smap[q]
    if tuple(b) == (a[0] + e[0], a[1] + e[1]):
        return 0.0
    terms = []
    if a[0] + e[0] < h and a[1] + e[1] < w:
        terms.append(np.sum((vals[tuple(b)] - vals[a[0] + e[0], a[1] + e[1]]) ** 2))
    if b[0] - e[0] >= 0 and b[1] - e[1] >= 0:
        terms.append(np.sum((vals[tuple(a)] - vals[b[0] - e[0], b[1] - e[1]]) ** 2))
    return float(np.mean(terms)) if terms else 0.0


def _total(vals, smap, wrap):
    """Summed seam cost of every right and down edge (across the wrap when ``wrap``)."""
    ho, wo = smap.shape[:2]
    out = 0.0
    for y in range(ho):
        for x in range(wo):
            for e in ((0, 1), (1, 0)):
                qy, qx = y + e[0], x + e[1]
                if qy >= ho or qx >= wo:
                    if not wrap:
                        continue
                    qy, qx = qy % ho, qx % wo
                out += _edge(vals, smap, (y, x), (qy, qx), e)
    return out


def _plain_sweep(vals, smap, wrap, anchor):
    """The sweep one texel at a time: the even texels, the odd ones, then the last row and
    column of an odd torus; each takes the candidate of least total seam cost plus
    ``anchor`` times its squared distance from the texel's own source."""
    ho, wo = smap.shape[:2]
    (h, w), out = vals.shape[:2], smap.copy()
    last_y, last_x = wrap and ho % 2 == 1, wrap and wo % 2 == 1
    order = [
        (y, x)
        for colour in (0, 1)
        for y in range(ho - last_y)
        for x in range(wo - last_x)
        if (y + x) % 2 == colour
    ]
    order += [(ho - 1, x) for x in range(wo)] if last_y else []
    order += [(y, wo - 1) for y in range(ho - last_y)] if last_x else []
    for y, x in order:
        best, pick = _total(vals, out, wrap), tuple(out[y, x])
        own = pick
        for dy, dx in STEPS:
            qy, qx = y + dy, x + dx
            if not (0 <= qy < ho and 0 <= qx < wo):
                if not wrap:
                    continue
                qy, qx = qy % ho, qx % wo
            cand = (out[qy, qx, 0] - dy, out[qy, qx, 1] - dx)
            if not (0 <= cand[0] < h and 0 <= cand[1] < w):
                continue
            out[y, x] = cand
            cost = _total(vals, out, wrap) + anchor * np.sum((vals[cand] - vals[own]) ** 2)
            if cost < best - 1e-9:
                best, pick = cost, cand
            out[y, x] = own
        out[y, x] = pick
    return out


def _blocky_map(rng, shape, exemplar, block):
    """A source map of ``block``-sided copies from random places, with a few stray texels."""
    ho, wo = shape
    yy, xx = np.mgrid[0:ho, 0:wo]
    offs = rng.integers(-4, 5, (ho // block + 1, wo // block + 1, 2))
    smap = np.stack([yy, xx], -1) + offs[yy // block, xx // block]
    stray = rng.uniform(size=shape) < 0.1
    smap[stray] = rng.integers(0, min(exemplar), (int(stray.sum()), 2))
    return np.clip(smap, 0, np.array(exemplar) - 1).astype(np.int32)


@pytest.mark.parametrize("wrap", [False, True])
@pytest.mark.parametrize("shape", [(8, 10), (7, 9), (9, 6)])
@pytest.mark.parametrize("anchor", [0.0, 0.7])
def test_close_seams_matches_a_plain_loop(rng, wrap, shape, anchor):
    vals = rng.standard_normal((12, 12, 3)).astype(np.float32)
    smap = _blocky_map(rng, shape, (12, 12), 3)
    got = close_seams(vals, smap, wrap, anchor)
    np.testing.assert_array_equal(got, _plain_sweep(vals, smap, wrap, anchor))
    assert np.any(got != smap)
    assert _total(vals, got, wrap) < _total(vals, smap, wrap)


def test_the_anchor_keeps_texels_near_their_own_source(rng):
    vals = rng.standard_normal((12, 12, 3)).astype(np.float32)
    smap = _blocky_map(rng, (30, 30), (12, 12), 3)
    moved = [np.sum(np.any(close_seams(vals, smap, False, a) != smap, axis=-1)) for a in (0, 1, 8)]
    assert moved[0] > moved[1] > moved[2]


def test_close_seams_is_the_same_at_any_thread_count(rng):
    vals = rng.standard_normal((40, 40, 4)).astype(np.float32)
    smap = _blocky_map(rng, (96, 97), (40, 40), 5)
    threads = numba.get_num_threads()
    try:
        outs = []
        for n in sorted({1, threads}):
            numba.set_num_threads(n)
            outs.append(close_seams(vals, smap, True, 0.5))
    finally:
        numba.set_num_threads(threads)
    for out in outs[1:]:
        np.testing.assert_array_equal(out, outs[0])


def test_the_closing_sweep_lowers_the_polish_s_seam_error_on_a_real_photograph(monkeypatch):
    # grass, whose default tile lost to the peer on seam error before the sweep (measured:
    # 0.013 against 0.050 without it)
    exemplar = photo_rgb("grass", size=64)
    feats = normalise(exemplar, 16)
    params = SynthesisParams(width=160, height=160, patch=16, overlap=5, seed=3)
    closed, _ = run_method(feats, params)
    monkeypatch.setattr(polish_module, "close_seams", lambda vals, smap, wrap, anchor: smap)
    stepped, _ = run_method(feats, params)
    assert seam_error(exemplar, closed, False) < 0.5 * seam_error(exemplar, stepped, False)
