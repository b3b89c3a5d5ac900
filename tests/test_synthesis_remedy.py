"""The automatic repetition remedy (``reuse`` unset): a lattice keeps the plain placement,
a repetitive plain map of a stochastic exemplar gets the lightest reuse cost that helps."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import thread_env
from scipy import ndimage

from hdt_pipeline.synthesis import SynthesisParams, prefetcher, remedy
from hdt_pipeline.synthesis.features import normalise
from hdt_pipeline.synthesis.quilt import place_patches
from hdt_pipeline.synthesis.remedy import (
    FINISH_REACH,
    LADDER,
    LATTICE,
    TARGET,
    connected_region,
    descriptor_stride,
    lattice_strength,
    off_centre_autocorrelation,
    remedied,
)
from hdt_pipeline.synthesis.repetition import distinctive_blocks, visible_repetition
from hdt_pipeline.synthesis.synthesize import run_method, synthesize_map

SIZE = 40
JOB = {"width": 80, "height": 80, "patch": 10, "overlap": 3}


def blotches(seed: int = 0) -> np.ndarray:
    """A stochastic exemplar: smooth noise, every region distinctive; (SIZE, SIZE, 3) float32."""
    rng = np.random.default_rng(seed)
    x = ndimage.gaussian_filter(rng.normal(size=(SIZE, SIZE, 3)), (2, 2, 0), mode="wrap")
    return normalise(x.astype(np.float32), 16)


def woven(seed: int = 0, cell: int = 10) -> np.ndarray:
    """A periodic exemplar: a cell repeated on a square lattice over faint noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:SIZE, 0:SIZE] * (2 * np.pi / cell)
    base = np.stack([np.sin(yy) * np.sin(xx), np.cos(xx), np.cos(yy)], axis=-1)
    return normalise((base + 0.2 * rng.normal(size=base.shape)).astype(np.float32), 16)


def test_lattice_strength_tells_a_lattice_from_noise():
    assert lattice_strength(woven()) >= LATTICE
    assert lattice_strength(blotches()) < 0.2


@pytest.mark.parametrize("method", ["quilt", "hybrid"])
def test_a_lattice_gets_the_plain_placement_byte_for_byte(method):
    feats = woven()
    auto = synthesize_map(feats, SynthesisParams(method=method, seed=3, **JOB))
    plain = synthesize_map(feats, SynthesisParams(method=method, seed=3, reuse=0.0, **JOB))
    np.testing.assert_array_equal(auto, plain)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_repetitive_stochastic_exemplar_gets_the_remedy(seed):
    feats = blotches()
    distinct = distinctive_blocks(feats, descriptor_stride(feats.shape[:2]))
    params = SynthesisParams(method="quilt", seed=seed, **JOB)
    plain, _ = place_patches(feats, SynthesisParams(method="quilt", seed=seed, reuse=0.0, **JOB))
    before = visible_repetition(plain, distinct).score
    assert before > TARGET  # the plain map repeats what the remedy is for
    smap, _, reuse = remedied(feats, params, place_patches)
    assert reuse in LADDER
    after = visible_repetition(smap, distinct).score
    assert after < 0.5 * before
    # the default goes the same way
    np.testing.assert_array_equal(synthesize_map(feats, params), smap)


def test_a_plain_map_without_repetition_is_kept():
    feats = blotches()
    # a tile smaller than the exemplar: a handful of patches, nothing repeated
    small = {**JOB, "width": 24, "height": 24}
    smap, _, reuse = remedied(feats, SynthesisParams(seed=0, **small), place_patches)
    assert reuse == 0.0
    plain, _ = place_patches(feats, SynthesisParams(seed=0, reuse=0.0, **small))
    np.testing.assert_array_equal(smap, plain)


def test_an_explicit_reuse_bypasses_the_rule():
    feats = blotches()
    given = synthesize_map(feats, SynthesisParams(method="quilt", seed=0, reuse=0.0, **JOB))
    auto = synthesize_map(feats, SynthesisParams(method="quilt", seed=0, **JOB))
    assert not np.array_equal(given, auto)


@pytest.mark.parametrize("method", ["quilt", "hybrid"])
def test_the_chosen_reuse_is_reported_and_reproduces_the_map(method):
    feats = blotches()
    asked = SynthesisParams(method=method, seed=0, **JOB)
    smap, as_run = run_method(feats, asked)
    assert asked.reuse is None and as_run.reuse in LADDER and as_run.jitter
    again, same = run_method(feats, as_run)
    np.testing.assert_array_equal(again, smap)
    assert same == as_run


def test_the_hybrid_rule_judges_its_resynthesized_maps():
    """The hybrid's rung is the first whose map, seams re-synthesized, is at or below TARGET.

    Seed 2: the quilted plain map is above TARGET, the re-synthesized one below (0.18), so
    a rule judging the quilted maps would take the 0.1 rung.
    """
    feats = blotches()
    distinct = distinctive_blocks(feats, descriptor_stride(feats.shape[:2]))
    _, as_run = run_method(feats, SynthesisParams(method="hybrid", seed=2, **JOB))
    quilted, _ = place_patches(feats, SynthesisParams(seed=2, reuse=0.0, **JOB))
    assert visible_repetition(quilted, distinct).score > TARGET
    rungs = (0.0, *LADDER)
    scores = []
    for rung in rungs:  # the maps as re-synthesized: the rule judges them before the polish
        p = SynthesisParams(method="hybrid", seed=2, reuse=rung, jitter=rung > 0, polish=0, **JOB)
        scores.append(visible_repetition(synthesize_map(feats, p), distinct).score)
    first = next((r for r, s in zip(rungs, scores, strict=True) if s <= TARGET), LADDER[-1])
    assert as_run.reuse == first


def test_connected_region_is_the_seed_s_label():
    """The centre's 4-connected region, grown run by run, is ndimage.label's (spirals too)."""
    rng = np.random.default_rng(4)
    spiral = np.zeros((15, 15), bool)
    for i in range(0, 8, 2):  # nested rings, each joined to the next by one gap
        spiral[i, i : 15 - i] = spiral[14 - i, i : 15 - i] = True
        spiral[i : 15 - i, i] = spiral[i : 15 - i, 14 - i] = True
        spiral[i + 1, i] = False
    masks = [rng.random((21, 17)) < q for q in (0.45, 0.6, 0.75)] + [spiral]
    for mask in masks:
        seed = tuple(np.argwhere(mask)[len(np.argwhere(mask)) // 2])
        labels, _ = ndimage.label(mask)
        np.testing.assert_array_equal(connected_region(mask, seed), labels == labels[seed])


def test_off_centre_lags_of_a_constant_feature_are_every_positive_lag():
    ac, away = off_centre_autocorrelation(np.ones((12, 12, 2), np.float32))
    assert not ac.any() and not away.any()
    assert lattice_strength(np.ones((12, 12, 2), np.float32)) == 0.0


def test_the_finish_runs_only_where_it_could_save_the_map(monkeypatch):
    """Each placed map's score before the finish decides whether it is finished: far
    above the target it is rejected as placed, near it is finished and judged finished;
    the last rung's map is always finished. (Placed in turn: with a worker thread
    the next rung's map is placed ahead, :func:`test_rungs_placed_ahead_...`.)"""
    monkeypatch.setattr(prefetcher, "cores_to_spare", lambda: False)
    feats = blotches()
    # scores the measure gives, in the order it is asked (placed maps and finished ones)
    scores = iter(
        [FINISH_REACH * TARGET + 0.01, 1.5 * TARGET, 1.1 * TARGET, 1.2 * TARGET, 0.5 * TARGET]
    )
    monkeypatch.setattr(
        remedy, "visible_repetition", lambda *a: type("R", (), {"score": next(scores)})
    )
    placed, finished = [], []

    def place(f, p, prog):
        placed.append(p.reuse)
        return np.full((4, 4, 2), len(placed), np.int32), np.zeros((4, 4), np.float32)

    def finish(smap, over, p):
        finished.append((p.reuse, int(smap[0, 0, 0])))

    smap, _, reuse = remedied(feats, SynthesisParams(seed=0, **JOB), place, finish)
    # plain: too far to save, no finish; 0.1: near, finished, still above; 0.2: near,
    # finished, below: kept
    assert placed == [0.0, *LADDER[:2]] and reuse == LADDER[1]
    assert finished == [(LADDER[0], 2), (LADDER[1], 3)] and smap[0, 0, 0] == 3
    # every rung too far: only the last rung's map is finished, and it is returned
    scores = iter([FINISH_REACH * TARGET + 1.0] * len(LADDER))
    placed.clear(), finished.clear()
    smap, _, reuse = remedied(feats, SynthesisParams(seed=0, **JOB), place, finish)
    assert reuse == LADDER[-1] and finished == [(LADDER[-1], len(LADDER) + 1)]


@pytest.mark.parametrize("method", ["quilt", "hybrid"])
def test_rungs_placed_ahead_on_a_worker_give_the_same_bytes(monkeypatch, method):
    """With a worker thread each rung's map is placed while the one before is judged (and
    the hybrid's k-coherence sets are computed while the patches are placed): the same
    map and rung as placing every map in turn in the caller."""
    feats = blotches()
    params = SynthesisParams(method=method, seed=1, **JOB)
    runs = []
    for spare in (False, True):
        monkeypatch.setattr(prefetcher, "cores_to_spare", lambda spare=spare: spare)
        runs.append(run_method(feats, params))
    (alone, as_alone), (ahead, as_ahead) = runs
    assert as_alone.reuse in LADDER  # the ladder was climbed
    np.testing.assert_array_equal(ahead, alone)
    assert as_ahead == as_alone


def test_a_rung_placed_ahead_and_not_needed_is_cancelled(monkeypatch):
    """The map kept at the first rung: the second rung's placement, begun ahead on the
    worker, stops at its next row of patches instead of running to its end."""
    monkeypatch.setattr(prefetcher, "cores_to_spare", lambda: True)
    scores = iter([2.0 * FINISH_REACH * TARGET, 0.5 * TARGET])
    monkeypatch.setattr(
        remedy, "visible_repetition", lambda *a: type("R", (), {"score": next(scores)})
    )
    rows = 400
    done: dict[float, int] = {}

    def place(f, p, prog):
        for row in range(rows):
            if p.reuse == LADDER[1]:
                time.sleep(0.002)  # long enough that the judge ends first
            done[p.reuse] = row + 1
            if prog is not None:
                prog(row + 1, rows, "patches")
        return np.full((4, 4, 2), int(10 * p.reuse), np.int32), np.zeros((4, 4), np.float32)

    smap, _, reuse = remedied(blotches(), SynthesisParams(seed=0, **JOB), place)
    assert reuse == LADDER[0] and smap[0, 0, 0] == int(10 * LADDER[0])
    assert done[0.0] == rows and done[LADDER[0]] == rows
    assert done[LADDER[1]] < rows  # begun ahead, then cancelled
    assert LADDER[2] not in done


#: Runs the remedied methods on :func:`blotches` and prints each map's sha256 and rung.
AT_THREADS = (
    "import hashlib, sys\n"
    "sys.path.insert(0, sys.argv[1])\n"
    "from test_synthesis_remedy import JOB, blotches\n"
    "from hdt_pipeline.synthesis import SynthesisParams\n"
    "from hdt_pipeline.synthesis.synthesize import run_method\n"
    "for method in ('quilt', 'hybrid'):\n"
    "    smap, as_run = run_method(blotches(), SynthesisParams(method=method, seed=1, **JOB))\n"
    "    print(method, as_run.reuse, hashlib.sha256(smap.tobytes()).hexdigest())\n"
)


def test_the_remedied_maps_are_the_same_bytes_at_one_and_two_threads():
    """In fresh processes at 1 numba thread (every map placed in turn) and at 2 (the next
    rung placed on the worker, the polish's kernels on 2 threads): the same maps, the same
    rungs."""
    runs = []
    for threads in (1, 2):
        proc = subprocess.run(
            [sys.executable, "-c", AT_THREADS, str(Path(__file__).parent)],
            env={**os.environ, **thread_env(threads)},
            capture_output=True,
            text=True,
            check=False,
        )
        assert proc.returncode == 0, proc.stderr
        runs.append(proc.stdout.split("\n"))
    assert runs[0] == runs[1]
    assert all(line.split()[1] in map(str, LADDER) for line in runs[0] if line)  # climbed
