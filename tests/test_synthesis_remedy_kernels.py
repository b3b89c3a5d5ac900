"""The remedy's kernels give exactly what the numpy / scipy expressions they replace gave."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from hdt_pipeline.synthesis._remedy_kernels import copy_blocks, nearest_apart_rows, shared_area
from hdt_pipeline.synthesis.quilt import _overlap_products, reuse_penalty
from hdt_pipeline.synthesis.repetition import (
    MAX_PARTNERS,
    NEAR_FRACTION,
    PERIOD_BIN,
    PERIODIC_SHARE,
    ROW_BLOCK,
    VISIBLE,
    Repetition,
    _nearest_apart,
    distinctive_copies,
    visible_repetition,
)


def ref_copy_blocks(smap, side, wrap):
    """Min and max filters of the displacement: one value over the block (the former code)."""
    ho, wo = smap.shape[:2]
    offset = smap.astype(np.int64) - np.indices((ho, wo)).transpose(1, 2, 0)
    mode = "wrap" if wrap else "nearest"
    same = np.ones((ho, wo), bool)
    for c in range(2):
        lo = ndimage.minimum_filter(offset[..., c], size=side, mode=mode)
        hi = ndimage.maximum_filter(offset[..., c], size=side, mode=mode)
        same &= lo == hi
    if not wrap:
        a, b = side // 2, side - 1 - side // 2
        inside = np.zeros_like(same)
        inside[a : ho - b, a : wo - b] = True
        same &= inside
    return same


def ref_nearest_apart(vec, ys, xs, side):
    """The masked minimum over whole blocks of the distance matrix (the former code)."""
    v = vec.astype(np.float64)
    sq = np.sum(v * v, axis=1)
    out = np.empty(v.shape[0])
    for lo in range(0, v.shape[0], ROW_BLOCK):
        hi = min(lo + ROW_BLOCK, v.shape[0])
        d = sq[lo:hi, None] + sq[None, :] - 2.0 * (v[lo:hi] @ v.T)
        overlap = (np.abs(ys[lo:hi, None] - ys[None, :]) < side) & (
            np.abs(xs[lo:hi, None] - xs[None, :]) < side
        )
        d[overlap] = np.inf
        out[lo:hi] = np.maximum(d.min(axis=1), 0.0)
    return out


def _patched_map(rng, shape, patch):
    """A source map of random copies of ``patch``-sided exemplar blocks (64 x 64 exemplar)."""
    ho, wo = shape
    smap = np.zeros((ho, wo, 2), np.int32)
    for y0 in range(0, ho, patch):
        for x0 in range(0, wo, patch):
            sy, sx = rng.integers(0, 64 - patch, 2)
            yy, xx = np.mgrid[0:patch, 0:patch]
            smap[y0 : y0 + patch, x0 : x0 + patch] = np.stack([sy + yy, sx + xx], -1)[
                : ho - y0, : wo - x0
            ]
    return smap


@pytest.mark.parametrize("wrap", [False, True])
@pytest.mark.parametrize(
    ("shape", "patch", "side"), [((40, 52), 11, 6), ((30, 30), 30, 7), ((9, 12), 12, 16)]
)
def test_copy_blocks_match_the_filters(wrap, shape, patch, side):
    rng = np.random.default_rng(3)
    smap = _patched_map(rng, shape, patch)
    if patch >= max(shape):  # one copy over the whole tile: every block wraps onto itself
        smap = (smap + np.array([5, 9], np.int32)) % 64
    want = ref_copy_blocks(smap, side, wrap)
    got = copy_blocks(smap, side, wrap)
    assert want.any() == (wrap or side <= min(shape))  # not all False by construction
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("patch", [4, 8, 32])
@pytest.mark.parametrize("n", [0, 1, 7, 45])
def test_shared_area_gives_the_overlap_products_bits(patch, n):
    rng = np.random.default_rng(n)
    shape = (97, 90) if patch == 32 else (40, 33)
    sources = rng.integers(0, min(shape), (n, 2))
    got = reuse_penalty(sources, shape, patch)
    np.testing.assert_array_equal(got, _overlap_products(sources, shape, patch))
    assert np.array_equal(shared_area(sources, *shape, patch), np.rint(got * patch**2))


def test_nearest_apart_gives_the_distance_matrix_bits():
    rng = np.random.default_rng(5)
    g = np.arange(0, 80, 2)
    ys, xs = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))  # 1600 blocks: 4 row blocks
    vec = rng.normal(size=(ys.size, 12)).astype(np.float32)
    vec[7] = vec[900]  # an exact look-alike apart: distance 0 (rounding below 0 clipped)
    want = ref_nearest_apart(vec, ys, xs, 10)
    np.testing.assert_array_equal(_nearest_apart(vec, ys, xs, 10), want)
    assert want[7] == 0.0
    alone = nearest_apart_rows(np.zeros((1, 1)), np.zeros(1), ys[:1], xs[:1], 0, 10)
    assert np.isinf(alone[0])


def ref_visible_repetition(smap, distinct, wrap):
    """The score as the pairs' arrays and ``np.unique`` computed it (the former code)."""
    ho, wo = smap.shape[:2]
    exemplar = distinct.shape
    side, ys, xs, keys = distinctive_copies(smap, distinct, wrap)
    order = np.argsort(keys, kind="stable")
    sk = keys[order]
    first, second = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for j in range(1, MAX_PARTNERS + 1):
        if j >= sk.size:
            break
        hit = np.flatnonzero(sk[:-j] == sk[j:])
        if hit.size == 0:
            break
        first.append(order[hit])
        second.append(order[hit + j])
    a, b = np.concatenate(first), np.concatenate(second)
    dy, dx = ys[b] - ys[a], xs[b] - xs[a]
    if wrap:
        dy = (dy + ho // 2) % ho - ho // 2
        dx = (dx + wo // 2) % wo - wo // 2
    flip = (dy < 0) | ((dy == 0) & (dx < 0))
    dy, dx = np.where(flip, -dy, dy), np.where(flip, -dx, dx)
    near = np.hypot(dy, dx) <= NEAR_FRACTION * max(exemplar)
    span = 2 * (wo // PERIOD_BIN) + 3
    code = (dy // PERIOD_BIN + ho) * span + (dx // PERIOD_BIN + wo // PERIOD_BIN + 1)
    periodic = np.zeros(code.size, bool)
    period = (0, 0)
    if code.size:
        values, inverse, counts = np.unique(code, return_inverse=True, return_counts=True)
        periodic = counts[inverse] >= PERIODIC_SHARE * ho * wo
        top = np.flatnonzero(code == values[np.argmax(counts)])
        period = (int(np.median(dy[top])), int(np.median(dx[top])))
    mode = "wrap" if wrap else "constant"
    cover = []
    for sel in (near, periodic):
        marked = np.zeros((ho, wo), bool)
        marked[ys[a[sel]], xs[a[sel]]] = True
        marked[ys[b[sel]], xs[b[sel]]] = True
        cover.append(ndimage.maximum_filter(marked, size=side, mode=mode))
    score = float(np.mean(cover[0] | cover[1]))
    return Repetition(
        score=score,
        near=float(np.mean(cover[0])),
        periodic=float(np.mean(cover[1])),
        period=period if periodic.any() else (0, 0),
        visible=score > VISIBLE,
    )


@pytest.mark.parametrize("wrap", [False, True])
@pytest.mark.parametrize(
    ("shape", "patch", "period"),
    [
        ((96, 128), 16, None),
        ((64, 64), 8, None),
        ((120, 90), 12, (24, 36)),
        ((240, 240), 12, (24, 24)),  # about 100 copies a key: more than MAX_PARTNERS
        ((20, 20), 20, None),
    ],
)
def test_visible_repetition_gives_what_the_pairs_arrays_gave(wrap, shape, patch, period):
    """The kernel's two passes over the pairs against the former arrays of every pair: the
    same score, near and periodic parts and period, on random copies (with few or many
    partners per key) and on a tile repeating one block of copies at a period."""
    rng = np.random.default_rng(patch)
    smap = _patched_map(rng, shape, patch)
    if period is not None:  # one block of copies again and again: a lattice of repeats
        py, px = period
        block = smap[:py, :px]
        smap = np.tile(block, (shape[0] // py + 1, shape[1] // px + 1, 1))[: shape[0], : shape[1]]
    distinct = rng.random((64, 64)) < 0.8
    want = ref_visible_repetition(smap, distinct, wrap)
    got = visible_repetition(smap, distinct, wrap)
    assert got == want
    if period is not None:
        assert want.periodic > 0.5 and want.period != (0, 0)  # the case is exercised
