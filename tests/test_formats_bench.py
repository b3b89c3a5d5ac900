"""``hdt bench formats --quick`` runs and reports what issue 17 asks for (slow: about 3 min)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hdt_pipeline.images import read_info


@pytest.mark.slow
def test_quick_formats_benchmark(tmp_path, hdt):
    proc = hdt("bench", "formats", "--quick", "--json", "--workdir", tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (result,) = json.loads(proc.stdout)["results"]
    reads, peaks, *rates, ubo = result["tables"]
    assert [t["title"].split(",")[0] for t in rates] == [
        "Rate against error: towel",
        "Rate against error: leather",
    ]
    assert [r[0] for r in reads["rows"]] == [
        "UBO2003 zip (JPEG)", "ATRIUM zip (HDR)", "UBO2014 .btf (DFMF, half, K = 32)",
    ]  # fmt: skip
    assert all(r[3] > 0 and r[4] > 0 and r[5] == pytest.approx(r[4] / r[3]) for r in reads["rows"])
    assert len(peaks["rows"]) == 4 and all(r[5] > 50 for r in peaks["rows"])  # MB, measured
    for material, rate in zip(("towel", "leather"), rates, strict=True):
        ks = [r[0] for r in rate["rows"][:-1]]
        assert ks == [4, 8, 16, 24, 32, 48, 64]
        assert rate["rows"][-1][0] == "float16 zarr (the store)"
        svd = np.array([r[3] for r in rate["rows"][:-1]])
        assert np.all(np.diff(svd) < 0) and np.all(svd > 0)  # more components, less error
        for r in rate["rows"][:-1]:  # quick: every K's half file decoded and compared too
            assert r[4] == pytest.approx(r[3], rel=0.05, abs=1e-4)
            assert r[2] > 1 and 0 < r[5] < 1  # r[5]: logluv
            # fmf: one S*V for the three channels, more ratio at the same K; its file too
            assert r[6] > r[2] and r[8] == pytest.approx(r[7], rel=0.05, abs=1e-4)
            assert r[9] >= 1 and r[10] > 0 and r[11] > 0  # kept, top m, analyze --keep m
            # the leather may exceed 1, the towel may not: the ranking keeps the leather's
            # specular peaks, and with so few kept they are the only taps of many dim
            # conditions; the blend is right (convex, exact on a Lambertian BTF:
            # tests/test_analysis_reconstruction.py), see analysis/reconstruction.py
            assert material == "leather" or r[10] < 1
            # the exact floors (Eckart-Young): at or below the sketch's errors
            assert 0 < r[12] <= r[3] * (1 + 1e-9) and 0 < r[13] <= r[7] * (1 + 1e-9)
        assert rate["rows"][-1][12:] == [None, None]
    assert all(passed for name, passed in result["checks"].items() if "analyze --keep m's" in name)
    (row,) = ubo["rows"]
    assert row[4] > 0 and 0 < row[6] <= row[5] * 4 and row[9] > 50  # ms, CPU ms, peak MB
    assert len(result["checks"]) == 16
    (plot,) = result["plots"]
    assert read_info(plot).width > 300
