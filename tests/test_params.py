"""Parameter dataclasses: every field declares its help and range; the CLI and errors use them."""

from __future__ import annotations

import argparse
import dataclasses

import pytest

from hdt_pipeline.analysis import AnalysisParams
from hdt_pipeline.capture import CaptureParams
from hdt_pipeline.cli import options
from hdt_pipeline.cli.main import main
from hdt_pipeline.errors import ParameterError
from hdt_pipeline.export import ExportParams
from hdt_pipeline.ingest import IngestParams
from hdt_pipeline.mapping import BakeParams, MapParams
from hdt_pipeline.params import PARAM, field_types
from hdt_pipeline.render import RenderParams
from hdt_pipeline.synthesis import SynthesisParams

ALL = (
    AnalysisParams,
    BakeParams,
    CaptureParams,
    ExportParams,
    IngestParams,
    MapParams,
    RenderParams,
    SynthesisParams,
)


@pytest.mark.parametrize("cls", ALL, ids=lambda c: c.__name__)
def test_every_field_is_declared_and_documented(cls):
    assert cls.__dataclass_params__.frozen
    kinds = field_types(cls)
    for f in dataclasses.fields(cls):
        spec = f.metadata[PARAM]
        assert spec.help, f"{cls.__name__}.{f.name} has no help"
        assert f"    {f.name} : " in cls.__doc__, f"{cls.__name__}.{f.name} is not documented"
        kind = kinds[f.name][0]
        if kind in (int, float) and f.name != "time":  # a time code is any finite number
            assert spec.range_text(), f"{cls.__name__}.{f.name} has no documented range"
            assert spec.range_text() in cls.__doc__
        if spec.choices is not None:
            assert all(repr(c) in cls.__doc__ for c in spec.choices)


@pytest.mark.parametrize("cls", [c for c in ALL if c not in (ExportParams, CaptureParams)])
def test_defaults_are_valid_and_every_limit_is_enforced(cls):
    cls()  # the defaults pass their own validation
    for f in dataclasses.fields(cls):
        spec = f.metadata[PARAM]
        for bad in ([spec.lo - 1] if spec.lo is not None else []) + (
            [spec.hi + 1] if spec.hi is not None else []
        ):
            with pytest.raises(ParameterError) as err:
                cls(**{f.name: bad})
            assert err.value.field == f.name and err.value.file is None
        if spec.choices is not None:
            with pytest.raises(ParameterError) as err:
                cls(**{f.name: "no-such-choice"})
            assert err.value.field == f.name


def test_options_take_defaults_from_the_dataclass():
    p = argparse.ArgumentParser()
    options.add_options(p, SynthesisParams)
    assert options.build(SynthesisParams, p.parse_args([])) == SynthesisParams()
    args = p.parse_args(["--k", "2", "--tileable", "--max-features", "8"])
    want = SynthesisParams(k=2, tileable=True, max_features=8)
    assert options.build(SynthesisParams, args) == want
    text = p.format_help()
    assert "(default: 0.05; range [0, 2])" in text  # --threshold, from the field's metadata
    assert "hybrid: quilting" in text  # the registry's summaries


def test_vector_options_parse_and_name_their_flag():
    p = argparse.ArgumentParser()
    options.add_options(p, MapParams)
    args = p.parse_args(["--camera-pos", "0,1,2", "--camera-up", "0,0,1"])
    params = options.build(MapParams, args)
    assert params.camera_pos == (0.0, 1.0, 2.0) and params.camera_up == (0.0, 0.0, 1.0)
    with pytest.raises(Exception, match="--camera-pos: expected 3 comma-separated numbers"):
        options.build(MapParams, p.parse_args(["--camera-pos", "0,1"]))


def test_a_parameter_error_shows_the_flag(capsys, tmp_path):
    assert main(["analyze", str(tmp_path / "s.hdt"), "--keep", "0"]) == 2
    assert capsys.readouterr().err == "error: --keep: expected a value in [1, inf], got 0\n"
    assert main(["ingest", str(tmp_path), "--out", str(tmp_path / "s.hdt"), "--size", "-1"]) == 2
    assert capsys.readouterr().err.startswith("error: --size: expected a value in [0, 16384]")
