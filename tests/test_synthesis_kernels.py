"""Each synthesis kernel against a plain-loop reference on a tiny case."""

from __future__ import annotations

import itertools
import sys

import numpy as np
import pytest
from numba import njit

from hdt_pipeline.synthesis import _kernels as K
from hdt_pipeline.synthesis.metrics import block_means, patch_means
from hdt_pipeline.synthesis.mincut import cut_mask
from hdt_pipeline.synthesis.overlap import OverlapSearch


# --------------------------------------------------------------------------- references
def ref_overlap_errors(feats, template, mask):
    h, w, _ = feats.shape
    p = template.shape[0]
    out = np.zeros((h - p + 1, w - p + 1))
    for y in range(h - p + 1):
        for x in range(w - p + 1):
            for r in range(p):
                for c in range(p):
                    if mask[r, c]:
                        out[y, x] += float(np.sum((template[r, c] - feats[y + r, x + c]) ** 2))
    return out


def ref_paths(rows, cols):
    """Every 8-connected top-to-bottom path through a (rows, cols) grid."""
    for start in range(cols):
        for steps in itertools.product((-1, 0, 1), repeat=rows - 1):
            path = [start]
            for s in steps:
                path.append(path[-1] + s)
            if all(0 <= c < cols for c in path):
                yield path


def ref_window(y, x, radius, shape, wrap, causal):
    """(oy, ox, qy, qx) of the output texels a neighbourhood of (y, x) compares.

    Causal: only texels visited before (y, x) in raster order, where they are
    once wrapped (across the wrap, the first rows follow the last).
    """
    ho, wo = shape
    for oy in range(-radius, radius + 1):
        for ox in range(-radius, radius + 1):
            qy, qx = y + oy, x + ox
            if wrap:
                qy, qx = qy % ho, qx % wo
            elif not (0 <= qy < ho and 0 <= qx < wo):
                continue
            if (oy, ox) == (0, 0) or (causal and (qy, qx) >= (y, x)):
                continue
            yield oy, ox, qy, qx


def ref_broken(smap, y, x, cy, cx, wrap, causal):
    """Neighbours of output (y, x) whose source is not (cy, cx) + their offset."""
    return sum(
        (smap[qy, qx, 0], smap[qy, qx, 1]) != (cy + dy, cx + dx)
        for dy, dx, qy, qx in ref_window(y, x, 1, smap.shape[:2], wrap, causal)
    )


#: The texels whose sources propose candidates, in the kernel's order (ties go to the
#: first proposed): the 3x3 block in raster order, starting from the centre and wrapping.
PROPOSERS = [divmod((j + 4) % 9, 3) for j in range(9)]
PROPOSERS = [(a - 1, b - 1) for a, b in PROPOSERS]


def ref_refine(smap, feats, kcoh, pixels, radius, wrap, causal, penalty=0.0):
    smap = smap.copy()
    ho, wo = smap.shape[:2]
    h, w, _ = feats.shape
    for y, x in pixels:
        cands = []
        for dy, dx in PROPOSERS:
            py, px = y + dy, x + dx
            if wrap:
                py, px = py % ho, px % wo
            elif not (0 <= py < ho and 0 <= px < wo):
                continue
            ny, nx = smap[py, px]
            for sy, sx in [(ny, nx)] + [divmod(int(f), w) for f in kcoh[ny, nx]]:
                c = (sy - dy, sx - dx)
                if 0 <= c[0] < h and 0 <= c[1] < w and c not in cands:
                    cands.append(c)
        best, choice = np.inf, (smap[y, x, 0], smap[y, x, 1])
        for cy, cx in cands:
            d = penalty * ref_broken(smap, y, x, cy, cx, wrap, causal)
            for oy, ox, qy, qx in ref_window(y, x, radius, (ho, wo), wrap, causal):
                ey = min(max(cy + oy, 0), h - 1)
                ex = min(max(cx + ox, 0), w - 1)
                g = feats[smap[qy, qx, 0], smap[qy, qx, 1]]
                d += float(np.sum((g.astype(np.float64) - feats[ey, ex]) ** 2))
            if d < best:
                best, choice = d, (cy, cx)
        smap[y, x] = choice
    return smap


def ref_seams(vals, smap, wrap):
    ho, wo = smap.shape[:2]
    h, w, _ = vals.shape
    cost = np.zeros((2, ho, wo))
    valid = np.zeros((2, ho, wo), bool)
    for e, (ey, ex) in enumerate([(0, 1), (1, 0)]):
        for y in range(ho):
            for x in range(wo):
                qy, qx = y + ey, x + ex
                if qy >= ho or qx >= wo:
                    if not wrap:
                        continue
                    qy, qx = qy % ho, qx % wo
                valid[e, y, x] = True
                a, b = smap[y, x], smap[qy, qx]
                if b[0] == a[0] + ey and b[1] == a[1] + ex:
                    continue
                terms = []
                if a[0] + ey < h and a[1] + ex < w:
                    terms.append(np.sum((vals[b[0], b[1]] - vals[a[0] + ey, a[1] + ex]) ** 2))
                if b[0] - ey >= 0 and b[1] - ex >= 0:
                    terms.append(np.sum((vals[a[0], a[1]] - vals[b[0] - ey, b[1] - ex]) ** 2))
                cost[e, y, x] = np.mean(terms) if terms else 0.0
    return cost, valid


# --------------------------------------------------------------------------- tests
@pytest.mark.parametrize("use_fft", [False, True])
def test_overlap_errors_match_loops(rng, use_fft, monkeypatch):
    feats = rng.normal(size=(11, 13, 3)).astype(np.float32)
    template = rng.normal(size=(5, 5, 3)).astype(np.float32)
    mask = rng.random((5, 5)) < 0.5
    search = OverlapSearch(feats, 5)
    monkeypatch.setattr(search, "use_fft", lambda known: use_fft)
    got = search.errors(template, mask)
    np.testing.assert_allclose(got, ref_overlap_errors(feats, template, mask), rtol=1e-4, atol=1e-3)


def test_overlap_search_picks_fft_only_when_cheaper():
    small = OverlapSearch(np.zeros((16, 16, 4), np.float32), 8)
    large = OverlapSearch(np.zeros((128, 128, 16), np.float32), 32)
    assert not small.use_fft(known=8 * 2)
    assert large.use_fft(known=32 * 8 * 2)


@pytest.mark.parametrize("shape", [(5, 3), (4, 4), (6, 2), (1, 5)])
def test_min_error_path_is_the_brute_force_minimum(rng, shape):
    err = rng.random(shape)
    path = K.min_error_path(err)
    assert np.all(np.abs(np.diff(path)) <= 1)
    assert path.min() >= 0 and path.max() < shape[1]
    best = min(sum(err[r, c] for r, c in enumerate(p)) for p in ref_paths(*shape))
    assert err[np.arange(shape[0]), path].sum() == pytest.approx(best)


def test_cut_follows_the_cheap_column():
    err = np.ones((8, 8))
    err[:, 2] = 0.0  # the left overlap (width 4) agrees perfectly along column 2
    new = cut_mask(err, (0, 4, 0, 0))
    assert not new[:, :2].any()
    assert new[:, 2:].all()
    # right side: mirror image
    new_r = cut_mask(err[:, ::-1], (0, 0, 0, 4))
    np.testing.assert_array_equal(new_r, new[:, ::-1])
    # top side: transpose
    np.testing.assert_array_equal(cut_mask(err.T, (4, 0, 0, 0)), new.T)


@pytest.mark.parametrize("penalty", [0.0, 1.5])
@pytest.mark.parametrize(
    "wrap,causal", [(False, False), (True, False), (False, True), (True, True)]
)
def test_refine_pixels_matches_loops(rng, wrap, causal, penalty):
    feats = rng.normal(size=(8, 9, 2)).astype(np.float32)
    smap = np.stack([rng.integers(0, 8, (6, 7)), rng.integers(0, 9, (6, 7))], -1).astype(np.int32)
    smap[2:5, 1:5] = np.stack(np.indices((3, 4)), -1) + np.array([3, 2])  # a coherent block to keep
    kcoh = rng.integers(0, 8 * 9, (8, 9, 2)).astype(np.int32)
    pixels = np.argwhere(np.ones((6, 7), bool)).astype(np.int32)[::-1].copy()
    expect = ref_refine(smap, feats, kcoh, pixels, 2, wrap, causal, penalty)
    got = smap.copy()
    changed = K.refine_pixels(got, feats, kcoh, pixels, 2, wrap, causal, penalty)
    np.testing.assert_array_equal(got, expect)
    assert changed > 0


@pytest.mark.parametrize("wrap,causal", [(False, False), (True, False), (True, True)])
def test_refine_pixels_pruning_keeps_the_choice_of_a_plain_scan(rng, wrap, causal):
    # the kernel orders candidates by their penalty and prunes them with bounds from
    # summaries of the features; the plain scan takes the first proposed of the
    # cheapest. Small integer features make exact ties common (the first must still
    # win) and 5 channels make the summary bound differ from the distance itself.
    for _ in range(3):
        feats = rng.integers(0, 3, (8, 9, 5)).astype(np.float32)
        smap = np.stack([rng.integers(0, 8, (6, 7)), rng.integers(0, 9, (6, 7))], -1)
        smap = smap.astype(np.int32)
        smap[1:4, 2:6] = np.stack(np.indices((3, 4)), -1) + np.array([2, 3])
        kcoh = rng.integers(0, 8 * 9, (8, 9, 3)).astype(np.int32)
        pixels = np.argwhere(np.ones((6, 7), bool)).astype(np.int32)
        expect = ref_refine(smap, feats, kcoh, pixels, 2, wrap, causal, 1.0)
        got = smap.copy()
        K.refine_pixels(got, feats, kcoh, pixels, 2, wrap, causal, 1.0)
        np.testing.assert_array_equal(got, expect)
    feats = rng.normal(size=(8, 9, 5)).astype(np.float32)
    expect = ref_refine(smap, feats, kcoh, pixels, 2, wrap, causal, 0.5)
    got = smap.copy()
    K.refine_pixels(got, feats, kcoh, pixels, 2, wrap, causal, 0.5)
    np.testing.assert_array_equal(got, expect)


def test_coherence_penalty_changes_the_choice(rng):
    # the same case with and without the penalty: it must matter somewhere
    feats = rng.normal(size=(8, 9, 2)).astype(np.float32)
    smap = np.stack([rng.integers(0, 8, (6, 7)), rng.integers(0, 9, (6, 7))], -1).astype(np.int32)
    smap[1:5, 1:6] = np.stack(np.indices((4, 5)), -1) + np.array([2, 2])
    kcoh = rng.integers(0, 8 * 9, (8, 9, 4)).astype(np.int32)
    pixels = np.argwhere(np.ones((6, 7), bool)).astype(np.int32)
    plain, kept = smap.copy(), smap.copy()
    K.refine_pixels(plain, feats, kcoh, pixels, 2, False, False, 0.0)
    K.refine_pixels(kept, feats, kcoh, pixels, 2, False, False, 50.0)
    jumps = [1.0 - float(np.mean(np.all(np.diff(m, axis=1) == [0, 1], -1))) for m in (plain, kept)]
    assert jumps[1] < jumps[0]


def test_broken_neighbours_matches_loops(rng):
    smap = np.stack([rng.integers(0, 3, (5, 6)), rng.integers(0, 3, (5, 6))], -1).astype(np.int32)
    for y, x, cy, cx in rng.integers(0, 5, (40, 4)):
        for wrap in (False, True):
            for causal in (False, True):
                got = K.broken_neighbours(smap, y, x, cy, cx, wrap, causal)
                assert got == ref_broken(smap, y, x, cy, cx, wrap, causal)
    ident = np.stack(np.indices((5, 6)), -1).astype(np.int32)
    assert K.broken_neighbours(ident, 2, 3, 2, 3, False, False) == 0
    assert K.broken_neighbours(ident, 0, 0, 0, 0, False, False) == 0
    assert K.broken_neighbours(ident, 0, 0, 0, 0, True, False) == 5  # the wrapped ones jump
    assert K.broken_neighbours(ident, 2, 3, 0, 0, False, True) == 4


@pytest.mark.parametrize("wrap", [False, True])
def test_seam_costs_match_loops(rng, wrap):
    vals = rng.normal(size=(7, 6, 3)).astype(np.float32)
    smap = np.stack([rng.integers(0, 7, (5, 4)), rng.integers(0, 6, (5, 4))], -1).astype(np.int32)
    smap[0, 1] = smap[0, 0] + [0, 1]  # one continuous edge at least
    cost, valid = K.seam_costs(vals, smap, wrap)
    ref_cost, ref_valid = ref_seams(vals, smap, wrap)
    np.testing.assert_array_equal(valid, ref_valid)
    np.testing.assert_allclose(cost, ref_cost, rtol=1e-5)
    assert cost[0, 0, 0] == 0.0


def test_nearest_patch_matches_brute_force(rng):
    ex = rng.normal(size=(9, 10, 2)).astype(np.float32)
    queries = rng.normal(size=(4, 3, 3, 2)).astype(np.float32)
    queries[1] = ex[2:5, 4:7]  # an exact copy
    start = np.array([[0, 0], [5, 5], [100, -3], [6, 7]], np.int64)[:, None]
    means = block_means(ex, queries)
    got = K.nearest_patch_ssd(ex, queries, start, *means)
    # more guesses, and no mean bound (all means 0: nothing skipped), give the same bits
    several = np.stack([start[:, 0], [[2, 4], [0, 0], [2, 4], [3, 1]]], axis=1)
    np.testing.assert_array_equal(K.nearest_patch_ssd(ex, queries, several, *means), got)
    unbounded = np.zeros_like(means[0]), np.zeros_like(means[1])
    np.testing.assert_array_equal(K.nearest_patch_ssd(ex, queries, start, *unbounded), got)
    ref = [
        min(
            float(np.sum((q.astype(np.float64) - ex[y : y + 3, x : x + 3]) ** 2))
            for y in range(7)
            for x in range(8)
        )
        for q in queries
    ]
    np.testing.assert_allclose(got, ref, rtol=1e-5)
    assert got[1] == 0.0


def test_patch_means_are_box_means(rng):
    vals = rng.normal(size=(7, 9, 2)).astype(np.float32)
    got = patch_means(vals, 3)
    assert got.shape == (5, 7, 2)
    np.testing.assert_allclose(got[4, 2], vals[4:7, 2:5].astype(np.float64).mean(axis=(0, 1)))
    np.testing.assert_allclose(got[0, 6], vals[0:3, 6:9].astype(np.float64).mean(axis=(0, 1)))


def test_combine_spectra_matches_loops(rng):
    shape = (4, 5, 3)
    s_hat = (rng.normal(size=shape) + 1j * rng.normal(size=shape)).astype(np.complex64)
    f_hat = (rng.normal(size=(3, 5, 3)) + 1j * rng.normal(size=(3, 5, 3))).astype(np.complex64)
    q_hat = (rng.normal(size=(5, 3)) + 1j * rng.normal(size=(5, 3))).astype(np.complex64)
    ref = np.zeros((5, 3), complex)
    for y in range(5):
        for x in range(3):
            ref[y, x] = np.conj(s_hat[3, y, x]) * q_hat[y, x]
            for k in range(3):
                ref[y, x] -= 2 * np.conj(s_hat[k, y, x]) * f_hat[k, y, x]
    np.testing.assert_allclose(K.combine_spectra(s_hat, f_hat, q_hat), ref, rtol=1e-5)


def test_window_read_error_and_paste_match_loops(rng):
    canvas = rng.normal(size=(7, 6, 2)).astype(np.float32)
    filled = rng.random((7, 6)) < 0.5
    feats = rng.normal(size=(9, 9, 2)).astype(np.float32)
    y0, x0, p, qy, qx = 5, 4, 4, 2, 3  # the window wraps on both axes
    old, known = K.read_window(canvas, filled, y0, x0, p)
    err = K.window_error(old, known, feats, qy, qx)
    take = rng.random((p, p)) < 0.5
    smap = np.zeros((7, 6, 2), np.int32)
    over = np.zeros((7, 6), np.float32)
    c2, s2, f2, o2 = canvas.copy(), smap.copy(), filled.copy(), over.copy()
    K.paste_patch(canvas, smap, filled, over, feats, y0, x0, qy, qx, take, err)
    for r in range(p):
        for c in range(p):
            y, x = (y0 + r) % 7, (x0 + c) % 6
            np.testing.assert_array_equal(old[r, c], c2[y, x])
            assert known[r, c] == f2[y, x]
            d = float(np.sum((c2[y, x] - feats[qy + r, qx + c]).astype(np.float64) ** 2))
            assert err[r, c] == pytest.approx(d if f2[y, x] else 0.0, rel=1e-5)
            if take[r, c]:
                c2[y, x], s2[y, x] = feats[qy + r, qx + c], (qy + r, qx + c)
            f2[y, x] = True
            o2[y, x] = max(o2[y, x], 0.5 * err[r, c])
    np.testing.assert_array_equal(canvas, c2)
    np.testing.assert_array_equal(smap, s2)
    np.testing.assert_array_equal(filled, f2)
    np.testing.assert_allclose(over, o2)


@pytest.mark.parametrize("wrap", [False, True])
def test_refine_pixels_skipping_clean_texels_changes_nothing(rng, wrap):
    # passes that skip the texels whose neighbourhood did not change since their last
    # visit end where passes over every texel end, and skip some
    feats = rng.normal(size=(12, 12, 3)).astype(np.float32)
    smap = np.stack([rng.integers(0, 12, (10, 11)), rng.integers(0, 12, (10, 11))], -1)
    smap = smap.astype(np.int32)
    kcoh = rng.integers(0, 12 * 12, (12, 12, 3)).astype(np.int32)
    pixels = np.argwhere(np.ones((10, 11), bool)).astype(np.int32)
    every, tracked = smap.copy(), smap.copy()
    dirty = np.ones((10, 11), bool)
    for causal in (True, False, False, False):
        K.refine_pixels(every, feats, kcoh, pixels, 2, wrap, causal, 0.4)
        K.refine_pixels(tracked, feats, kcoh, pixels, 2, wrap, causal, 0.4, dirty)
        np.testing.assert_array_equal(tracked, every)
    assert not dirty.all()


# --------------------------------------------------------------------------- SciPy's bits
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize(("h", "w", "p"), [(24, 24, 8), (19, 26, 7)])
def test_fft_makes_scipy_fft_s_transforms_to_the_bit(rng, dtype, h, w, p):
    """:mod:`~hdt_pipeline.synthesis._fft` without the scipy.fft package, the same bytes."""
    from scipy import fft as sfft

    from hdt_pipeline.synthesis import _fft

    stack = rng.normal(size=(3, p, p)).astype(dtype)
    rows = _fft.rfft(stack, n=w, axis=2)
    np.testing.assert_array_equal(rows, sfft.rfft(stack, n=w, axis=2))
    assert rows.dtype == sfft.rfft(stack, n=w, axis=2).dtype
    cols = _fft.fft(rows, n=h, axis=1)
    np.testing.assert_array_equal(cols, sfft.fft(rows, n=h, axis=1))
    np.testing.assert_array_equal(_fft.irfft2(cols, s=(h, w)), sfft.irfft2(cols, s=(h, w)))
    image = rng.normal(size=(2, h, w)).astype(dtype)
    np.testing.assert_array_equal(_fft.rfft2(image), sfft.rfft2(image))
    np.testing.assert_array_equal(_fft.rfft2(image[0]), sfft.rfft2(image[0]))
    with pytest.raises(ValueError, match="spectra"):
        _fft.irfft2(cols, s=(h, w + 2))


def test_combine_spectra_adds_the_channels_in_order(rng):
    """The row-wise loops add each element's channel products in channel order: the bits of
    a per-element sum (complex64 throughout, as the kernel)."""
    s_hat, f_hat = (
        (rng.normal(size=(n, 6, 5)) + 1j * rng.normal(size=(n, 6, 5))).astype(np.complex64)
        for n in (4, 3)
    )
    q_hat = (rng.normal(size=(6, 5)) + 1j * rng.normal(size=(6, 5))).astype(np.complex64)

    @njit
    def per_element(s_hat, f_hat, q_hat):
        nk, h, wf = f_hat.shape
        out = np.empty((h, wf), np.complex64)
        for y in range(h):
            for x in range(wf):
                cross = np.complex64(0.0)
                for k in range(nk):
                    cross += np.conj(s_hat[k, y, x]) * f_hat[k, y, x]
                out[y, x] = np.conj(s_hat[nk, y, x]) * q_hat[y, x] - np.float32(2.0) * cross
        return out

    got = K.combine_spectra(s_hat, f_hat, q_hat).view(np.uint32)
    np.testing.assert_array_equal(got, per_element(s_hat, f_hat, q_hat).view(np.uint32))


def test_fft_falls_back_to_the_ordinary_import_where_the_file_is_not_found(monkeypatch):
    import importlib.machinery

    from scipy.fft._pocketfft import pypocketfft

    from hdt_pipeline.synthesis import _fft

    monkeypatch.setattr(importlib.machinery, "EXTENSION_SUFFIXES", [".not-a-suffix"])
    assert _fft.pocketfft.__wrapped__() is pypocketfft  # already imported: that module
    monkeypatch.delitem(sys.modules, _fft.MODULE)  # not imported, its file not found
    fallback = _fft.pocketfft.__wrapped__()
    assert fallback.__name__ == _fft.MODULE and sys.modules[_fft.MODULE] is fallback
    x = np.arange(8.0, dtype=np.float32)
    np.testing.assert_array_equal(
        fallback.r2c(x, (0,), True, 0, None, 1), pypocketfft.r2c(x, (0,), True, 0, None, 1)
    )
