"""The real-photograph part of ``hdt bench synthesize`` on tiny crops: rows, checks, sheets."""

from __future__ import annotations

import pytest

from benchmarks import synthesis_photos as sp
from benchmarks.synthesize import analysed, image_store


@pytest.mark.slow
def test_photos_table_reports_every_synthesizer_and_checks(tmp_path, monkeypatch):
    monkeypatch.setattr(sp, "TUNING", {"grass": sp.TUNING["grass"]})
    monkeypatch.setattr(sp, "HELD_OUT", {"ihc": sp.HELD_OUT["ihc"]})
    tables, checks, plots = sp.photos_table(
        1, tmp_path, lambda p, i, n: analysed(image_store(p, i, n)), "hybrid", None, 48, 96
    )
    assert [t.title.split(",")[0] for t in tables] == [
        "Real photographs",
        "Real photographs",
    ]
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
    if any(row[1] == sp.PEER for row in tables[0].rows):
        assert f"no worse than {sp.PEER}" in names
    assert len(plots) == 2 and all(p.endswith(".png") for p in plots)
