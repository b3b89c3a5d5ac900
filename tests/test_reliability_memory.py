"""The memory benchmark's measuring: a child's own peak, and the fitted growth."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.memory import MB, measure, slope, worst_step
from hdt_pipeline.errors import HdtError


def test_a_child_peak_does_not_include_the_parent(tmp_path):
    """The parent holds 600 MB; the child (hdt --version) must report far less."""
    ballast = np.ones(600 * 1024 * 1024 // 8)
    m = measure(["--version"], tmp_path / "version.log")
    assert 10 * MB < m.peak_rss < 0.5 * ballast.nbytes
    assert "hdt_pipeline" in (tmp_path / "version.log").read_text()


def test_a_failing_command_names_its_log(tmp_path):
    with pytest.raises(HdtError, match=r"check\.log"):
        measure(["check", tmp_path / "missing.hdt"], tmp_path / "check.log")


def test_slope_recovers_a_line():
    n = [19, 361, 3025]
    a, b = slope(n, [100.0 + 2.5 * x for x in n])
    assert a == pytest.approx(100.0) and b == pytest.approx(2.5)


def test_worst_step_sees_a_bump_the_fit_smooths_over():
    n = [361, 3025, 16129]
    peaks = [1000 * MB, 4000 * MB, 2200 * MB]  # up then down: the fit's slope is small
    assert slope(n, peaks)[1] < 0.1 * MB
    worst = worst_step(n, peaks, noise=64 * MB)
    assert worst == pytest.approx((3000 - 64) * MB / (3025 - 361))
    assert worst_step(n, [100 * MB, 130 * MB, 150 * MB], noise=64 * MB) == 0.0
