"""The real-photograph part of ``hdt bench synthesize`` on tiny crops: rows, checks, sheets."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import synthesis_photos as sp
from benchmarks.synthesize import analysed, image_store
from hdt_pipeline.synthesis.metrics import structure_distance
from hdt_pipeline.synthesis.perceptual import perceptual_distance


def _noise(shape, seed):
    return np.random.default_rng(seed).random(shape).astype(np.float32)


def test_against_the_exemplar_itself_is_the_statistics_themselves():
    ex, tile = _noise((32, 32, 3), 0), _noise((64, 64, 3), 1)
    got = sp.against_photograph(ex, ex, tile)
    assert got["structure_photo"] == structure_distance(ex, tile, False)
    assert got["perceptual_photo"] == perceptual_distance(ex, tile)


def test_crop_noise_is_zero_for_a_photograph_no_larger_than_the_crop():
    photo = _noise((40, 40, 3), 2)
    noise = sp.crop_noise(photo, 40)
    assert noise["crops"] == 1
    assert noise["structure_photo"] == 0.0 and noise["perceptual_photo"] == 0.0
    assert noise["first_structure_photo"] == noise["structure_photo"]


def test_crop_noise_sees_a_photograph_that_is_not_stationary():
    # the left half noise, the right half smooth stripes: every crop strays from the whole,
    # far more than the crops of a photograph that is noise throughout
    yy = np.arange(64, dtype=np.float32)[:, None, None] * np.ones((1, 32, 3), np.float32)
    mixed = np.concatenate([_noise((64, 32, 3), 3), 0.5 + 0.5 * np.sin(yy / 3.0)], axis=1)
    even = sp.crop_noise(_noise((64, 64, 3), 4), 32)
    uneven = sp.crop_noise(mixed, 32)
    assert even["crops"] == uneven["crops"] == 4
    for key in sp.PHOTO_STATISTICS:
        assert uneven[key] > 3 * even[key]
    left = mixed[:32, :32]
    assert uneven["first_perceptual_photo"] == perceptual_distance(mixed, left)


def test_crop_noise_spreads_at_most_its_count_of_crops():
    noise = sp.crop_noise(_noise((96, 80, 3), 5), 16)
    assert noise["crops"] == sp.NOISE_CROPS


def test_photograph_rows_name_both_statistics_and_mark_a_missing_peer():
    res = {
        "hybrid": {
            "structure": 0.1,
            "perceptual": 0.2,
            "structure_photo": 0.3,
            "perceptual_photo": 0.4,
        }
    }
    noise = {
        "structure_photo": 0.5,
        "perceptual_photo": 0.6,
        "first_structure_photo": 0.7,
        "first_perceptual_photo": 0.8,
        "crops": 4,
    }
    rows = sp.photograph_rows("grass (tuning)", res, noise, "hybrid")
    assert [r[1] for r in rows] == ["(c) structure", "perceptual"]
    assert rows[0][2:] == ["0.7", "0.5 (4 crops)", "0.1", "-", "0.3", "-"]
    res[sp.PEER] = {
        "structure": 1.0,
        "perceptual": 2.0,
        "structure_photo": 3.0,
        "perceptual_photo": 4.0,
    }
    rows = sp.photograph_rows("grass (tuning)", res, noise, "hybrid")
    assert rows[1][5] == "2" and rows[1][7] == "4"


@pytest.mark.slow
def test_photos_table_reports_every_synthesizer_and_checks(tmp_path, monkeypatch):
    monkeypatch.setattr(sp, "TUNING", {"grass": sp.TUNING["grass"]})
    monkeypatch.setattr(sp, "HELD_OUT", {"ihc": sp.HELD_OUT["ihc"]})
    runs, real = [], sp.run_resynthesizer

    def counted(ex8, size, run):
        runs.append(run)
        return real(ex8, size, run)

    monkeypatch.setattr(sp, "run_resynthesizer", counted)
    tables, checks, plots = sp.photos_table(
        2, tmp_path, lambda p, i, n: analysed(image_store(p, i, n)), "hybrid", None, 48, 96
    )
    assert [t.title.split(",")[0] for t in tables[:2]] == [
        "Real photographs",
        "Real photographs",
    ]
    assert len(tables) == 3
    assert "tuning set" in tables[0].title and "held-out set" in tables[1].title
    who = [row[1] for row in tables[0].rows]
    assert [w.split(" (")[0] for w in who[:4]] == ["pixel", "quilt", "hybrid", "optimize"]
    assert "reuse" in who[2]  # the default's row says what the automatic remedy chose
    assert sp.PLAIN["hybrid"] in who
    for row in tables[0].rows + tables[1].rows:
        assert all(float(v) >= 0 for v in row[2:7])
        assert 0 <= float(row[6]) <= 1
    names = " ".join(checks)
    assert "tuning grass: the default (hybrid) not visibly repetitive" in names
    assert "held-out ihc" in names
    # the peer too is a mean over as many tiles as the seeds, each its own run
    assert runs == [0, 1, 0, 1]
    assert {row[7].split("/")[1] for row in tables[0].rows + tables[1].rows} == {"2"}
    assert f"no worse than {sp.PEER}" in names
    assert len(plots) == 2 and all(p.endswith(".png") for p in plots)
    photo = tables[-1]
    assert "whole photograph" in photo.title
    assert [row[0] for row in photo.rows] == ["grass (tuning)"] * 2 + ["ihc (held-out)"] * 2


def test_a_judged_tile_s_verdict_counts_only_for_that_tile(monkeypatch):
    smap = np.zeros((4, 5, 2), np.int32)
    smap[..., 1] = np.arange(5)
    tile = sp.tile_fingerprint(smap)
    assert len(tile) == 16 and tile == sp.tile_fingerprint(smap.astype(np.int64))
    moved = smap.copy()
    moved[0, 0] = 1
    assert sp.tile_fingerprint(moved) != tile
    monkeypatch.setattr(sp, "JUDGED_TILES", {("grass", "hybrid"): (tile, True)})
    assert sp.verdict("grass", "hybrid", tile) is True
    assert sp.verdict("grass", "hybrid", sp.tile_fingerprint(moved)) is None
    assert sp.verdict("grass", "pixel", tile) is sp.VERDICTS[("grass", "pixel")]
    assert sp.verdict("nuts", "hybrid", tile) is None
