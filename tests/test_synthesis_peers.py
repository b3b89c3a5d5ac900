"""The synthesis benchmark's peer: one run per seed, and its tiles' source maps read back."""

import numpy as np
from scipy import ndimage

from benchmarks import synthesis_peers as peers


def test_run_zero_is_the_plain_canvas_and_the_others_are_seeded_shifts():
    assert peers.peer_shift(0) == (0, 0)
    shifts = [peers.peer_shift(r) for r in range(1, 9)]
    assert shifts == [peers.peer_shift(r) for r in range(1, 9)]  # the same runs, the same shifts
    assert all(1 <= d <= peers.PEER_SHIFT for s in shifts for d in s)
    assert len(set(shifts)) == len(shifts)


def _exemplar(seed: int = 0) -> np.ndarray:
    """A 24 x 24 8-bit exemplar of coloured noise on a few levels (many exact colours)."""
    rng = np.random.default_rng(seed)
    return (rng.integers(0, 6, (24, 24, 3)) * 40).astype(np.uint8)


def test_each_run_is_a_tile_of_exemplar_pixels_and_runs_differ():
    ex8 = _exemplar()
    colours = {tuple(c) for c in ex8.reshape(-1, 3)}
    tiles = []
    for run in (0, 1, 2):
        got = peers.run_resynthesizer(ex8, 32, run)
        assert not isinstance(got, str), got
        tile, seconds = got
        assert tile.shape == (32, 32, 3) and tile.dtype == np.uint8 and seconds > 0
        assert {tuple(c) for c in tile.reshape(-1, 3)} <= colours  # it copies pixels
        tiles.append(tile)
    again, _ = peers.run_resynthesizer(ex8, 32, 1)
    assert np.array_equal(again, tiles[1])  # a run is reproducible
    assert not np.array_equal(tiles[0], tiles[1]) and not np.array_equal(tiles[1], tiles[2])


def _blocky_copy(ex: np.ndarray, block: int, n: int, seed: int) -> np.ndarray:
    """A source map of n x n blocks, each a verbatim copy of a random exemplar block."""
    rng = np.random.default_rng(seed)
    h, w = ex.shape[:2]
    smap = np.zeros((n * block, n * block, 2), np.int32)
    yy, xx = np.mgrid[:block, :block]
    for by in range(n):
        for bx in range(n):
            sy, sx = rng.integers(0, h - block), rng.integers(0, w - block)
            smap[by * block : (by + 1) * block, bx * block : (bx + 1) * block] = np.stack(
                [sy + yy, sx + xx], -1
            )
    return smap


def test_recovered_sources_are_the_copied_ones_where_single_pixels_are_ambiguous():
    # grey levels: each occurs about 150 times in the exemplar, so a pixel's colour alone
    # names its source in one case of 150 (the former recovery tried 64 at most)
    rng = np.random.default_rng(3)
    smooth = ndimage.gaussian_filter(rng.standard_normal((64, 64)), 1.0)
    levels = np.digitize(smooth, np.quantile(smooth, np.linspace(0, 1, 28)[1:-1]))
    ex8 = np.repeat((levels * 9).astype(np.uint8)[..., None], 3, axis=2)
    truth = _blocky_copy(ex8, 16, 6, seed=1)
    tile = ex8[truth[..., 0], truth[..., 1]]
    got, exact = peers.recover_source_map(ex8, tile)
    assert exact == 1.0
    assert np.array_equal(ex8[got[..., 0], got[..., 1]], tile)  # every source has the colour
    assert np.mean(np.all(got == truth, -1)) >= 0.95

    def runs(smap):  # texels continuing their left neighbour's source
        return np.mean(np.all(smap[:, 1:] - smap[:, :-1] == (0, 1), -1))

    assert abs(runs(got) - runs(truth)) <= 0.03


def test_a_colour_the_exemplar_lacks_maps_to_the_origin():
    ex8 = _exemplar()
    tile = np.zeros((4, 4, 3), np.uint8)
    tile[:] = (1, 2, 3)  # levels of 40 only in the exemplar
    tile[0, 0] = ex8[5, 7]
    got, exact = peers.recover_source_map(ex8, tile)
    assert exact == 1 / 16
    assert np.all(got[1:] == 0) and np.array_equal(ex8[got[0, 0, 0], got[0, 0, 1]], ex8[5, 7])
