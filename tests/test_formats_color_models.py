"""The writer's colour model 11 (log luminance + chroma / Y): encoding, decoded errors, files."""

from __future__ import annotations

import numpy as np
import pytest

from hdt_pipeline import grids
from hdt_pipeline.capture.render import render_conditions
from hdt_pipeline.errors import ParameterError
from hdt_pipeline.formats.color_models import decode_logluv, encode_logluv
from hdt_pipeline.formats.ubo2014_reader import BtfReader
from hdt_pipeline.formats.ubo2014_writer import K_LADDER, write_btf


@pytest.fixture(scope="module")
def leather():
    g = grids.grid("coarse")
    return g.conditions, render_conditions("leather", g.conditions, 8)[:, :6, :5]


def _rel(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    """Per-channel relative RMSE, (C,)."""
    d = (got.astype(np.float64) - want).reshape(-1, want.shape[-1])
    w = want.astype(np.float64).reshape(-1, want.shape[-1])
    return np.sqrt((d**2).sum(0) / (w**2).sum(0))


def test_logluv_round_trips_linear_rgb():
    rgb = np.random.default_rng(0).uniform(0.0, 20.0, (50, 3)).astype(np.float32)
    enc = encode_logluv(rgb)
    np.testing.assert_allclose(enc[:, 0], np.log(rgb @ [0.299, 0.587, 0.114] + 1e-5), rtol=1e-4)
    np.testing.assert_allclose(decode_logluv(enc.copy()), rgb, rtol=1e-4, atol=1e-5)


def test_logluv_file_decodes_its_factors_and_reports_the_decoded_error(tmp_path, leather):
    conditions, texels = leather
    path = tmp_path / "leather.btf"
    summary = write_btf(path, texels, conditions, components=4, color_model="logluv")
    assert summary["color_model"] == "logluv" and summary["components"] == [4, 4, 4]
    with BtfReader(path) as btf:
        assert btf.header.color_model == 11
        raw = np.stack([u @ s.T for u, s in (btf.factors(c) for c in range(3))], axis=-1)
        want = decode_logluv(raw).reshape(-1, 6, 5, 3)
        got = btf.read_conditions(np.arange(btf.header.n_conditions))
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
        # the summary's error is the file's, decoded, against the source (file rows = source rows)
        np.testing.assert_allclose(summary["rel_error"], _rel(got, texels), rtol=1e-4)


def test_logluv_max_error_takes_the_least_ladder_k(tmp_path, leather):
    conditions, texels = leather
    errors = {}
    for k in (4, 6):
        s = write_btf(
            tmp_path / f"k{k}.btf", texels, conditions, components=k, color_model="logluv"
        )
        errors[k] = max(s["rel_error"])
    assert errors[6] < errors[4]
    target = (errors[4] + errors[6]) / 2
    s = write_btf(tmp_path / "e.btf", texels, conditions, max_error=target, color_model="logluv")
    assert s["components"] == [6, 6, 6] and 6 in K_LADDER and max(s["rel_error"]) <= target
    with pytest.raises(ParameterError, match="max_error"):
        write_btf(
            tmp_path / "x.btf",
            texels,
            conditions,
            max_error=1e-9,
            max_components=3,
            color_model="logluv",
        )
    assert not (tmp_path / "x.btf").exists()


def test_logluv_needs_three_channels(tmp_path, leather):
    conditions, texels = leather
    four = np.concatenate([texels, texels[..., :1]], axis=-1)
    with pytest.raises(ParameterError, match="color_model"):
        write_btf(tmp_path / "f.btf", four, conditions, components=2, color_model="logluv")
    assert not (tmp_path / "f.btf").exists()


def test_export_params_take_the_color_model():
    from hdt_pipeline.export.params import ExportParams

    assert ExportParams(format="btf", components=2).color_model == "rgb"
    assert ExportParams(format="btf", components=2, color_model="logluv").color_model == "logluv"
    with pytest.raises(ParameterError, match="color_model"):
        ExportParams(format="btf", components=2, color_model="yuv")
