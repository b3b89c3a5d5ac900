"""``hdt bench ingest --quick`` runs and reports what the issue asks for."""

from __future__ import annotations

from benchmarks import run_benchmarks


def test_quick_ingest_benchmark(tmp_path):
    (result,) = run_benchmarks(["ingest"], True, tmp_path)
    (table,) = result.tables
    assert table.columns[:6] == ["", "images", "seconds", "CPU s", "images/s", "MB/s"]
    baseline, ours = table.rows
    assert baseline[1] == ours[1] == 361  # coarse: 19 x 19 conditions
    assert ours[4] > 0 and ours[6] > 0  # images/s and peak RSS measured
    assert "ratio ours/baseline" in table.note
    for step in ("decode", "convert + checks", "CRC-32C", "tile layout", "store write"):
        assert f"{step} " in table.note
    assert result.checks == {"the ingested store passes check_store": True}
    assert not (tmp_path / "ingest" / "bench.hdt").exists()
