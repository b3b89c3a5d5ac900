"""The remedy's kernels give exactly what the numpy / scipy expressions they replace gave."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from hdt_pipeline.synthesis._remedy_kernels import copy_blocks, nearest_apart_rows, shared_area
from hdt_pipeline.synthesis.quilt import _overlap_products, reuse_penalty
from hdt_pipeline.synthesis.repetition import ROW_BLOCK, _nearest_apart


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
