"""The perceptual statistic and the visible-repetition measure on made-up and real exemplars."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import TEST_DATA
from scipy import ndimage

from hdt_pipeline.images import read_image
from hdt_pipeline.synthesis.perceptual import (
    gabor_kernels,
    perceptual_distance,
    quantiles,
    sliced_wasserstein,
)
from hdt_pipeline.synthesis.repetition import (
    VISIBLE,
    copy_side,
    copy_texels,
    distinctive_blocks,
    visible_repetition,
)

GRASS = TEST_DATA / "textures" / "skimage" / "grass.png"


@pytest.fixture(scope="module")
def grass():
    return read_image(GRASS).astype(np.float64)


def test_sliced_wasserstein_of_a_shift(rng):
    a = rng.standard_normal((4000, 3))
    dirs = np.eye(3)
    assert sliced_wasserstein(a, a, dirs) == 0.0
    # shifting every point by c along the axes moves each quantile by c
    shifted = a + np.array([0.5, 0.0, 0.0])
    assert sliced_wasserstein(a, shifted, dirs) == pytest.approx(0.25 / 3, rel=1e-6)


@pytest.mark.parametrize("n", [1, 2, 3, 257, 5000])
def test_quantiles_are_numpy_s_bit_for_bit(rng, n):
    x = rng.standard_normal((n, 4)) * np.array([1.0, 1e-9, 1e9, 0.0])
    x[: n // 2, 0] = 0.25  # ties
    qs = np.concatenate([(np.arange(256) + 0.5) / 256, [0.0, 0.5, 1.0]])
    np.testing.assert_array_equal(quantiles(x, qs), np.quantile(x, qs, axis=0))


def test_gabor_kernels_ignore_a_constant():
    for k in gabor_kernels(8.0):
        assert abs(k.sum()) < 1e-12
        assert k.shape[0] % 2 == 1


def test_perceptual_separates_the_same_texture_from_others(grass):
    ex, other = grass[:128, :128], grass[200:456, 200:456]
    same = perceptual_distance(ex, other)
    rng = np.random.default_rng(0)
    shuffled = rng.permutation(other.reshape(-1, 1)).reshape(other.shape)
    blurred = ndimage.gaussian_filter(other, (2, 2, 0))
    assert perceptual_distance(ex, ex) == pytest.approx(0.0, abs=1e-12)
    assert same < 0.05
    for changed in (shuffled, blurred):
        assert perceptual_distance(ex, changed) > 5 * same


def _copies_map(origins, block, shape):
    """A source map of ``block x block`` copies of the exemplar at ``origins``, in raster order."""
    ho, wo = shape
    smap = np.zeros((ho, wo, 2), np.int32)
    k = 0
    for y0 in range(0, ho, block):
        for x0 in range(0, wo, block):
            oy, ox = origins[k % len(origins)]
            k += 1
            yy, xx = np.mgrid[0:block, 0:block]
            smap[y0 : y0 + block, x0 : x0 + block] = np.stack([oy + yy, ox + xx], -1)[
                : ho - y0, : wo - x0
            ]
    return smap


def test_copy_texels_match_a_brute_force(rng):
    smap = _copies_map([(0, 0), (10, 20), (30, 5)], 12, (40, 50))
    side = 7
    got = copy_texels(smap, side, False)
    a = side // 2
    for y in range(40):
        for x in range(50):
            inside = a <= y < 40 - (side - 1 - a) and a <= x < 50 - (side - 1 - a)
            if not inside:
                assert not got[y, x]
                continue
            win = smap[y - a : y - a + side, x - a : x - a + side].astype(int)
            off = win - np.indices((side, side)).transpose(1, 2, 0)
            assert got[y, x] == bool(np.all(off == off[0, 0]))


def test_repeated_distinctive_copies_are_visible_and_scattered_sources_are_not(grass):
    ex = grass[:128, :128]
    distinct = distinctive_blocks(ex)
    assert distinct.mean() > 0.9  # grass has no look-alike blocks
    # the same two 64 x 64 regions pasted over and over: every copy has a twin nearby
    repeated = visible_repetition(_copies_map([(0, 0), (64, 64)], 64, (256, 256)), distinct)
    assert repeated.visible and repeated.score > 0.8
    # the 16 disjoint 64 x 64 blocks of a 256 x 256 exemplar, shuffled: copies, never twice
    big = distinctive_blocks(grass[:256, :256])
    origins = [(y, x) for y in range(0, 256, 64) for x in range(0, 256, 64)][::-1]
    unique = visible_repetition(_copies_map(origins, 64, (256, 256)), big)
    assert unique.score == 0.0 and not unique.visible
    rng = np.random.default_rng(1)
    scattered = np.stack([rng.integers(0, 128, (256, 256)), rng.integers(0, 128, (256, 256))], -1)
    assert visible_repetition(scattered.astype(np.int32), distinct).score == 0.0
    assert 0.0 < VISIBLE < 1.0


def test_a_period_far_away_is_still_a_repeat(grass):
    ex = grass[:64, :64]
    distinct = distinctive_blocks(ex)
    # one 64 x 64 copy repeated every 64 texels: near repeats and one period
    rep = visible_repetition(_copies_map([(0, 0)], 64, (320, 320)), distinct)
    assert rep.score > 0.9 and rep.periodic > 0.5
    assert rep.period in ((0, 64), (64, 0))


def test_blocks_of_a_periodic_exemplar_are_not_distinctive():
    yy, xx = np.mgrid[0:96, 0:96]
    cells = (np.sin(2 * np.pi * xx / 12) * np.sin(2 * np.pi * yy / 12))[..., None]
    assert copy_side((96, 96)) == 12
    assert distinctive_blocks(cells).mean() < 0.05
