"""The conditions a frame has read (``lookup/shading.py``, :class:`Texels`): each row is read
once, gained and texel-major, whatever the order and the number of reads; the room it
keeps spare takes later rows without moving the ones held."""

from __future__ import annotations

import numpy as np
import pytest
from test_render_support import make_store

from hdt_pipeline.lookup.gains import tap_gains
from hdt_pipeline.lookup.shading import Texels
from hdt_pipeline.store import open_store, read_conditions


@pytest.fixture(scope="module", params=["float16", "float32"])
def store(request, tmp_path_factory):
    path = tmp_path_factory.mktemp("texels") / "t.hdt"
    return open_store(make_store(path, "coarse", 6, dtype=request.param))


def expected(store, rows):
    """(H, W, k, C) float32: the rows read as float32, times their gains, texel-major."""
    gains = tap_gains(store.conditions[rows]).astype(np.float32)
    return (read_conditions(store, rows) * gains[:, None, None, None]).transpose(1, 2, 0, 3)


@pytest.mark.parametrize("spare", [0.0, 0.5])
def test_rows_read_in_pieces_are_the_gained_rows_bit_for_bit(store, spare):
    texels = Texels(store, spare=spare)
    first = np.array([3, 40, 41, 200])
    row_of = texels.rows_for(first)
    assert texels.texels.shape[2] == (4 if spare == 0.0 else 6)
    second = np.array([0, 3, 41, 300, 360])  # 3 and 41 are held already: 3 more, grown
    row_of = texels.rows_for(second)
    assert texels.rows.tolist() == [3, 40, 41, 200, 0, 300, 360]
    assert texels.texels.shape[2] == (7 if spare == 0.0 else 11)
    every = np.union1d(first, second)
    got = texels.texels[:, :, row_of[every]]
    assert got.dtype == np.float32 and got.tobytes() == expected(store, every).tobytes()


def test_spare_room_is_used_before_growing_and_never_exceeds_the_store(store):
    texels = Texels(store, spare=0.5)
    texels.rows_for(np.arange(4))
    held = texels.texels
    texels.rows_for(np.arange(6))  # two more fit in the spare room
    assert texels.texels is held and texels.rows.size == 6
    texels.rows_for(np.arange(store.n))
    assert texels.texels.shape[2] == store.n  # grown, but not past every condition
    every = np.arange(store.n)
    got = texels.texels[:, :, texels.rows_for(every)[every]]
    assert got.tobytes() == expected(store, every).tobytes()
