"""``hdt bench synthesize --quick`` runs and reports what the issue asks for."""

from __future__ import annotations

import pytest

from benchmarks import run_benchmarks
from benchmarks.synthesis_photos import HELD_OUT, TUNING
from benchmarks.synthesize import QUICK


@pytest.mark.slow
def test_quick_synthesis_benchmark(tmp_path):
    (result,) = run_benchmarks(["synthesize"], True, tmp_path)
    methods = result.tables[0]
    assert methods.title.startswith("Synthesis quality: methods x materials")
    assert "of 1 seed" in methods.title and QUICK.seeds == 1
    towel = [row for row in methods.rows if row[0] == "towel"]
    assert [row[1] for row in towel[:3]] == ["pixel", "quilt", "hybrid"]
    for row in towel:  # (a)-(c) are scores >= 0, (d) a fraction
        assert all(float(cell) >= 0 for cell in row[2:5]) and 0 <= row[5] <= 1
    names = " ".join(result.checks)
    # the weave claim was withdrawn (#21): the default must be within one standard error of the best
    default = "the default (hybrid) within one standard error"
    for claim in ("towel: quilt beats pixel", f"weave: {default}", "fig 10(c)", "speed"):
        assert claim in names
    # the default timed on every real photograph, as the 2 s goal states it
    (speed,) = [t for t in result.tables if t.title.startswith("Speed on the real photographs")]
    assert len(speed.rows) == len(TUNING) + len(HELD_OUT)
    assert all(0 < seconds < 60 for row in speed.rows for seconds in row[1:])
    assert any(k.startswith("speed: the default on every photograph") for k in result.checks)
