"""Graph-cut seams: each move is the best of its kind, the map stays a source map, and
the repetition penalty keeps copies apart."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hdt_pipeline.synthesis import _graphcut_kernels as K
from hdt_pipeline.synthesis import graphcut as G
from hdt_pipeline.synthesis._remedy_kernels import copy_blocks, copy_blocks_in
from hdt_pipeline.synthesis.repetition import visible_repetition


def ref_term(feats, y, x, a, b, tile, wrap):
    """What labels a and b show at (y, x), compared (numpy, float64)."""
    h, w = feats.shape[:2]
    src = []
    for lab in (a, b):
        sy, sx = y - lab[0], x - lab[1]
        if wrap:
            sy, sx = sy % tile[0], sx % tile[1]
        if not (0 <= sy < h and 0 <= sx < w):
            return K.OUTSIDE
        src.append(feats[sy, sx].astype(np.float64))
    return float(np.linalg.norm(src[0] - src[1]))


def ref_energy(feats, lab, wrap, penalty=None):
    """Kwatra's seam cost over every right and lower neighbour pair (plus unary penalties)."""
    ho, wo = lab.shape[:2]
    e = 0.0 if penalty is None else float(penalty.sum())
    for y in range(ho):
        for x in range(wo):
            for dy, dx in ((0, 1), (1, 0)):
                qy, qx = y + dy, x + dx
                if wrap:
                    qy, qx = qy % ho, qx % wo
                elif qy >= ho or qx >= wo:
                    continue
                a, b = tuple(lab[y, x]), tuple(lab[qy, qx])
                if a != b:
                    e += ref_term(feats, y, x, a, b, (ho, wo), wrap)
                    e += ref_term(feats, qy, qx, a, b, (ho, wo), wrap)
    return e


def _solve(feats, lab, alpha, wrap):
    """The kernel's move over the whole tile, solved by max flow: the new labels."""
    ho, wo = lab.shape[:2]
    zeros = np.zeros((ho, wo))
    nodes, source, sink, ei, ej, ew = K.expansion_terms(
        feats, lab, alpha[0], alpha[1], 0, 0, ho, wo, wrap, zeros, zeros, G.SCALE
    )
    out = lab.copy()
    took = G.taking_alpha(nodes, source, sink, ei, ej, ew)
    out[took[:, 0], took[:, 1]] = alpha
    return out, nodes


@pytest.mark.parametrize("wrap", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_expansion_move_is_the_best_move(wrap, seed):
    """Against every assignment of the move's variables, by brute force."""
    rng = np.random.default_rng(seed)
    feats = rng.normal(size=(5, 5, 3)).astype(np.float32)
    ho, wo = 3, 4
    choices = np.array([(0, 0), (1, -1), (-1, 1), (0, 2)])
    lab = choices[rng.integers(0, len(choices), (ho, wo))].astype(np.int64)
    if wrap:
        lab %= np.array([ho, wo])
    alpha = choices[rng.integers(0, len(choices))].copy()
    if wrap:
        alpha %= np.array([ho, wo])
    got, nodes = _solve(feats, lab, alpha, wrap)
    best = np.inf
    for bits in itertools.product([False, True], repeat=nodes.shape[0]):
        trial = lab.copy()
        for (y, x), b in zip(nodes, bits, strict=True):
            if b:
                trial[y, x] = alpha
        best = min(best, ref_energy(feats, trial, wrap))
    # capacities are rounded to 1 / SCALE: the cut is optimal up to that per term
    assert ref_energy(feats, got, wrap) <= best + 4 * ho * wo / G.SCALE
    # the variables: texels that can show alpha and do not yet
    for y, x in nodes:
        assert tuple(lab[y, x]) != tuple(alpha)


@pytest.mark.parametrize("wrap", [False, True])
def test_labels_and_sources_are_inverse(wrap):
    rng = np.random.default_rng(3)
    smap = np.stack([rng.integers(0, 16, (20, 24)), rng.integers(0, 12, (20, 24))], -1)
    smap = smap.astype(np.int32)
    lab = G.labels_of(smap, wrap)
    np.testing.assert_array_equal(G.sources_of(lab, wrap), smap)
    if wrap:
        assert lab.min() >= 0 and (lab[..., 0] < 20).all() and (lab[..., 1] < 24).all()


def _patch_map(rng, exemplar, tile, patch, step):
    """Random exemplar patches laid on a grid of ``step`` (later ones over earlier)."""
    h, w = exemplar
    smap = np.zeros((*tile, 2), np.int32)
    ys, xs = np.indices((patch, patch))
    for y0 in range(0, tile[0], step):
        for x0 in range(0, tile[1], step):
            qy, qx = rng.integers(0, h - patch + 1), rng.integers(0, w - patch + 1)
            yy, xx = ys + y0, xs + x0
            ok = (yy < tile[0]) & (xx < tile[1])
            smap[yy[ok], xx[ok], 0] = qy + ys[ok]
            smap[yy[ok], xx[ok], 1] = qx + xs[ok]
    return smap


def test_relocated_seams_cost_no_more_and_stay_inside_the_exemplar():
    rng = np.random.default_rng(5)
    feats = rng.normal(size=(32, 32, 4)).astype(np.float32)
    feats[..., 0] += np.linspace(-2, 2, 32)[:, None]  # something for the cuts to follow
    smap = _patch_map(rng, (32, 32), (40, 40), 12, 9)
    distinct = np.ones((32, 32), bool)
    out = G.relocate_seams(feats, smap, distinct, 0.0, False)
    assert out.dtype == np.int32 and out.shape == smap.shape
    assert out[..., 0].min() >= 0 and out[..., 0].max() < 32
    assert out[..., 1].min() >= 0 and out[..., 1].max() < 32
    before = ref_energy(feats, G.labels_of(smap, False), False)
    after = ref_energy(feats, G.labels_of(out, False), False)
    assert after < 0.9 * before
    # deterministic
    np.testing.assert_array_equal(out, G.relocate_seams(feats, smap, distinct, 0.0, False))


def test_a_tileable_map_is_relocated_across_its_edges():
    """On a torus, copies crossing the tile's edge keep one label and the wrapped seams
    count: the toroidal seam cost falls and every source stays in the exemplar."""
    rng = np.random.default_rng(6)
    feats = rng.normal(size=(24, 24, 3)).astype(np.float32)
    smap = _patch_map(rng, (24, 24), (36, 36), 12, 9)
    smap = np.roll(smap, (5, 7), axis=(0, 1))  # copies across the edges
    out = G.relocate_seams(feats, smap, np.ones((24, 24), bool), 0.0, True)
    assert 0 <= out.min() and out[..., 0].max() < 24 and out[..., 1].max() < 24
    before = ref_energy(feats, G.labels_of(smap, True), True)
    after = ref_energy(feats, G.labels_of(out, True), True)
    assert after < 0.9 * before


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_repetition_penalty_keeps_copies_apart(seed):
    """A small exemplar quilted into a large tile reuses its regions close together:
    free seams keep (or merge) the repeated copies, the penalty parts more of them."""
    rng = np.random.default_rng(seed)
    feats = rng.normal(size=(32, 32, 4)).astype(np.float32)
    smap = _patch_map(rng, (32, 32), (80, 80), 14, 10)
    distinct = np.ones((32, 32), bool)
    free = visible_repetition(G.relocate_seams(feats, smap, distinct, 0.0, False), distinct)
    kept = visible_repetition(G.relocate_seams(feats, smap, distinct, 4.0, False), distinct)
    assert kept.score < 0.9 * free.score
    # nothing is distinctive: no penalty, the free result
    plain = np.zeros((32, 32), bool)
    np.testing.assert_array_equal(
        G.relocate_seams(feats, smap, plain, 4.0, False),
        G.relocate_seams(feats, smap, distinct, 0.0, False),
    )
    np.testing.assert_array_equal(
        G.relocate_seams(feats, smap, None, 4.0, False),
        G.relocate_seams(feats, smap, distinct, 0.0, False),
    )


@pytest.mark.parametrize("wrap", [False, True])
def test_label_boxes_are_those_of_each_label_s_texels(wrap):
    """Counts and boxes in one pass match numpy's unique and per-label extremes (on a
    torus, each texel taken nearest its label's first texel)."""
    rng = np.random.default_rng(4)
    ho, wo = 37, 29
    keys = rng.integers(0, 9, ho * wo).astype(np.int64)
    uniq, counts, lo_y, lo_x, hi_y, hi_x = K.label_boxes(
        keys, np.argsort(keys, kind="stable"), ho, wo, wrap
    )
    want, first, want_counts = np.unique(keys, return_index=True, return_counts=True)
    np.testing.assert_array_equal(uniq, want)
    np.testing.assert_array_equal(counts, want_counts)
    for u, k in enumerate(want):
        ys, xs = np.divmod(np.nonzero(keys == k)[0], wo)
        if wrap:
            fy, fx = divmod(int(first[u]), wo)
            ys = (ys - fy + ho // 2) % ho + fy - ho // 2
            xs = (xs - fx + wo // 2) % wo + fx - wo // 2
        assert (lo_y[u], lo_x[u], hi_y[u], hi_x[u]) == (ys.min(), xs.min(), ys.max(), xs.max())


def _copy_keys(smap, side, wrap, w):
    """Each copy texel's source ``row w + col``, -1 elsewhere, over the whole tile."""
    copy = copy_blocks(smap, side, wrap)
    return np.where(copy, smap[..., 0] * w + smap[..., 1], -1).astype(np.int32)


@pytest.mark.parametrize("wrap", [False, True])
def test_copy_blocks_of_a_rectangle_are_those_of_the_whole_tile(wrap):
    rng = np.random.default_rng(7)
    smap = _patch_map(rng, (32, 32), (45, 38), 13, 8)
    whole = copy_blocks(smap, 6, wrap)
    for _ in range(20):
        hh, ww = rng.integers(1, 46), rng.integers(1, 39)
        if wrap:
            y0, x0 = rng.integers(-45, 45), rng.integers(-38, 38)
        else:
            y0, x0 = rng.integers(0, 46 - hh), rng.integers(0, 39 - ww)
        out = np.zeros(whole.shape, bool)
        copy_blocks_in(smap, 6, wrap, y0, x0, hh, ww, out)
        rows, cols = np.arange(y0, y0 + hh) % 45, np.arange(x0, x0 + ww) % 38
        inside = np.zeros_like(out)
        inside[np.ix_(rows, cols)] = True
        np.testing.assert_array_equal(out[inside], whole[inside])
        assert not out[~inside].any()


def _index(smap, side, wrap, w, bands, cell=16, state=None):
    """Refresh the copy index of ``smap`` from ``state`` (keys, dirty, starts, copies),
    or from nothing (every cell dirty): the new state."""
    if state is None:
        keys = np.full(smap.shape[:2], -1, np.int32)
        dirty = np.ones((-(-smap.shape[0] // cell), -(-smap.shape[1] // cell)), bool)
        state = keys, dirty, np.zeros(w * w * bands + 1, np.int64), np.empty((0, 2), np.int32)
    keys, dirty, starts, copies = state
    scratch = np.zeros(smap.shape[:2], bool)
    starts, copies = K.refresh_copies(
        smap, side, wrap, dirty, cell, keys, scratch, w, bands, starts, copies
    )
    return keys, dirty, starts, copies


def _groups(starts, copies):
    """Each group's entries as a set of (row, col)."""
    return [set(map(tuple, copies[a:b].tolist())) for a, b in itertools.pairwise(starts)]


@pytest.mark.parametrize("wrap", [False, True])
def test_the_copies_found_again_where_moves_changed_the_map_are_those_of_the_map(wrap):
    """After moves that each mark their box, refreshing the dirty cells gives the copy
    texels of the whole changed map (a partial last cell included), and the index
    carried over and amended is the one built afresh."""
    rng = np.random.default_rng(11)
    tile, side, cell, bands = (70, 61), 6, 16, 5
    smap = _patch_map(rng, (32, 32), tile, 14, 10)
    state = _index(smap, side, wrap, 32, bands, cell)
    np.testing.assert_array_equal(state[0], _copy_keys(smap, side, wrap, 32))
    assert not state[1].any()
    for _ in range(6):
        bh, bw = rng.integers(3, 20, 2)
        y0, x0 = rng.integers(-10 if wrap else 0, tile[0] - bh), rng.integers(0, tile[1] - bw)
        rows, cols = np.arange(y0, y0 + bh) % tile[0], np.arange(x0, x0 + bw) % tile[1]
        qy, qx = rng.integers(0, 32 - bh), rng.integers(0, 32 - bw)
        ys, xs = np.indices((bh, bw))
        smap[np.ix_(rows, cols)] = np.stack([qy + ys, qx + xs], -1)  # a new copy there
        K.mark_changed(state[1], cell, *tile, y0, x0, bh, bw, side // 2, wrap)
    assert 0 < state[1].sum() < state[1].size  # only some cells are found again
    keys, _, starts, copies = _index(smap, side, wrap, 32, bands, cell, state)
    np.testing.assert_array_equal(keys, _copy_keys(smap, side, wrap, 32))
    _, _, fresh_starts, fresh = _index(smap, side, wrap, 32, bands, cell)
    np.testing.assert_array_equal(starts, fresh_starts)
    assert _groups(starts, copies) == _groups(fresh_starts, fresh)
    assert copies.shape[0] == (keys >= 0).sum()
    ys, xs = copies[:, 0], copies[:, 1]  # each entry in the group of its source and band
    group = np.repeat(np.arange(starts.size - 1), np.diff(starts))
    np.testing.assert_array_equal(group, keys[ys, xs] * bands + ys * bands // tile[0])


def ref_box_penalties(lab, alpha, box, keys, distinct, reach, wrap, weight):
    """A texel pays under a label when another copy texel within reach shows the
    distinctive exemplar texel it would show (every copy texel visited)."""
    ho, wo = lab.shape[:2]
    h, w = distinct.shape
    by0, bx0, bh, bw = box
    qy, qx = np.nonzero(keys >= 0)
    out = np.zeros((2, bh, bw))
    for r, c, t in itertools.product(range(bh), range(bw), range(2)):
        y, x = (by0 + r) % ho, (bx0 + c) % wo
        ly, lx = lab[y, x] if t == 0 else alpha
        sy, sx = y - ly, x - lx
        if wrap:
            sy, sx = sy % ho, sx % wo
        if not (0 <= sy < h and 0 <= sx < w) or not distinct[sy, sx]:
            continue
        dy, dx = np.abs(qy - y), np.abs(qx - x)
        if wrap:
            dy, dx = np.minimum(dy, ho - dy), np.minimum(dx, wo - dx)
        near = (keys[qy, qx] == sy * w + sx) & ((qy != y) | (qx != x))
        near &= dy**2 + dx**2 <= reach**2
        out[t, r, c] = weight if near.any() else 0.0
    return out


@pytest.mark.parametrize("wrap", [False, True])
@pytest.mark.parametrize(("reach", "bands"), [(7.5, 12), (30.0, 3), (200.0, 1)])
def test_box_penalties_see_every_copy_within_reach(wrap, reach, bands):
    """The index by source and band of rows visits only the rows near a texel, and
    misses none of them (on a torus, across its edges too)."""
    rng = np.random.default_rng(int(reach))
    tile = (90, 64)
    smap = _patch_map(rng, (24, 24), tile, 12, 8)
    lab = G.labels_of(smap, wrap)
    distinct = rng.random((24, 24)) < 0.8
    assert K.index_bands(tile[0], reach) == bands
    keys, _, starts, copies = _index(G.sources_of(lab, wrap), 6, wrap, 24, bands)
    hits = 0
    for by0 in (-8 if wrap else 0, 40, 78):
        box = (by0, 5, 12, 30)
        alpha = lab[(by0 + 20) % tile[0], 20]
        got = K.box_penalties(lab, *alpha, *box, starts, copies, bands, distinct, reach, wrap, 1.5)
        want = ref_box_penalties(lab, alpha, box, keys, distinct, reach, wrap, 1.5)
        np.testing.assert_array_equal(np.stack(got), want)
        hits += int((want > 0).sum())
    assert hits > 0


def test_seam_errors_are_the_halved_squared_distance_at_the_seams():
    rng = np.random.default_rng(8)
    feats = rng.normal(size=(10, 10, 2)).astype(np.float32)
    smap = np.zeros((6, 6, 2), np.int32)
    ys, xs = np.indices((6, 6))
    smap[..., 0], smap[..., 1] = ys, xs
    smap[:, 3:, 0] += 2  # a vertical seam between columns 2 and 3
    over = K.seam_errors(feats, G.labels_of(smap, False), False)
    assert (over[:, [0, 1, 4, 5]] == 0).all()
    for y in range(6):
        a = feats[y, 2] - feats[y + 2 if y + 2 < 10 else 9, 2]
        if y + 2 < 10:
            assert over[y, 2] == pytest.approx(0.5 * float(a @ a), rel=1e-5)
    assert (over[:, 2] > 0).all() and (over[:, 3] > 0).all()


def test_the_hybrid_s_graph_cut_seams_cost_less_than_its_strips_on_a_photograph():
    """End to end on a real photograph (grass, 64 x 64 crop, 128 x 128 tile): the default
    hybrid moves its seams, and they cost far less than quilting's strip cuts, the plain
    placement and the re-synthesis being the same."""
    from conftest import TEST_DATA

    from hdt_pipeline.images import read_image
    from hdt_pipeline.synthesis import SynthesisParams
    from hdt_pipeline.synthesis.features import normalise
    from hdt_pipeline.synthesis.synthesize import run_method

    grey = read_image(TEST_DATA / "textures" / "skimage" / "grass.png")[:64, :64, :1]
    feats = normalise(np.repeat(grey, 3, axis=2).astype(np.float32), 16)
    job = dict(width=128, height=128, patch=16, overlap=4, reuse=0.0, polish=0, seed=1)
    cut, _ = run_method(feats, SynthesisParams(**job))
    strips, _ = run_method(feats, SynthesisParams(seams="strips", **job))
    assert not np.array_equal(cut, strips)
    cost = [ref_energy(feats, G.labels_of(m, False), False) for m in (cut, strips)]
    assert cost[0] < 0.8 * cost[1]
