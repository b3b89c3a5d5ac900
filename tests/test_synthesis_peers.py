"""The synthesis benchmark's peer: Resynthesizer run more than once on one exemplar."""

import numpy as np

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
