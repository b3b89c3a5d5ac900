"""``hdt bench cli``: whole-process timings beside the stages' own (the quick run is slow)."""

from __future__ import annotations

import pytest

from benchmarks import cli


def test_stage_seconds_reads_each_summary_form():
    assert cli.stage_seconds({"seconds": 2.5}) == 2.5
    assert cli.stage_seconds({"timings": {"synthesis_s": 1.0, "metrics_s": 0.25}}) == 1.25
    assert cli.stage_seconds({"seconds": {"read": 0.5, "bake": 1.0}}) == 1.5
    assert cli.stage_seconds({"seconds": {"setup": 1.0}, "seconds_total": 3.0}) == 3.0
    # analyze: its steps and their total, which is not added to them again
    assert cli.stage_seconds({"seconds": {"ranking": 1.0, "write": 0.5, "total": 1.75}}) == 1.75
    assert cli.stage_seconds({"store": "x"}) is None and cli.stage_seconds(None) is None


@pytest.mark.slow
def test_quick_run_fills_both_tables(tmp_path):
    result = cli.run(quick=True, workdir=tmp_path)
    commands, scaling = result.tables
    labels = [row[0] for row in commands.rows]
    assert labels[0] == "--help" and "render" in labels
    assert {f"synthesize {m}" for m in cli.METHODS} <= set(labels)
    help_row = commands.rows[0]
    assert help_row[1] > 0 and help_row[2] > 0  # a first run and a warm run of --help
    for row in commands.rows[1:]:
        assert row[3] != "-" and row[4] > 1.0  # the process costs more than the stage in it
    assert len(scaling.rows) == len(cli.METHODS) * 2 * len(cli.QUICK.scaling)
    assert all(row[-1] > 0 for row in scaling.rows)  # a peak RSS was read
    shares = [k for k in result.checks if "sampled metrics <=" in k]
    assert len(shares) == len(cli.METHODS) * 2  # each method, tileable and not, at the tile
