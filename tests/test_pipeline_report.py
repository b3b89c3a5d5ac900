"""report.html: pictures, one row per stage, figures with paths relative to the page."""

from __future__ import annotations

from hdt_pipeline.pipeline.report import write_report


def test_report_lists_stages_figures_and_pictures(tmp_path):
    run = {
        "seconds": 12.5,
        "stages": {
            "towel/ingest": {
                "status": "ran",
                "seconds": 4.25,
                "summary": {
                    "store": str(tmp_path / "materials" / "towel" / "store.hdt"),
                    "conditions": 3025,
                    "colorspace": {"input": ["x"]},
                },
            },
            "render": {
                "status": "cached",
                "seconds": 0.0,
                "summary": {"conditions_read": 385, "seconds": {"raster": 0.5}},
            },
        },
    }
    page = write_report(
        tmp_path / "report.html", "demo <1>", run, [("render.png", "the frame")], ["note & co"]
    ).read_text()
    assert "<title>demo &lt;1&gt;</title>" in page
    assert "<td>towel/ingest</td><td>ran</td><td>4.25</td>" in page
    assert "<td>render</td><td>cached</td>" in page
    assert "<td>materials/towel/store.hdt</td>" in page and str(tmp_path) not in page
    assert "<th>conditions_read</th><td>385</td>" in page
    assert "<th>seconds.raster</th><td>0.5</td>" in page
    assert "<img src='render.png' alt='the frame'>" in page
    assert "note &amp; co" in page
    assert "colorspace" not in page  # nested non-numeric summaries are left out


def test_report_embeds_the_viewer_and_plots_and_folds_the_tables(tmp_path):
    from hdt_pipeline.pipeline import report_plots

    run = {
        "seconds": 3.0,
        "stages": {
            "towel/synthesize": {
                "status": "ran",
                "seconds": 3.0,
                "summary": {
                    "method": "hybrid",
                    "metrics": {"seam_error": 0.01, "structure": 0.05},
                    "timings": {"synthesis_s": 2.0, "metrics_s": 0.5},
                },
            },
            "render": {"status": "cached", "seconds": 0.0, "summary": {"seconds": {"raster": 1.5}}},
        },
    }
    plots = [report_plots.stage_times(run), report_plots.synthesis_metrics(run)]
    assert all(p is not None and p.startswith(b"\x89PNG") for p in plots)
    assert report_plots.synthesis_metrics({"stages": {}}) is None
    assert report_plots.kept_error({"none": tmp_path}) is None
    page = write_report(
        tmp_path / "report.html", "demo", run, [], [], plots=[(p, "a plot") for p in plots],
        viewer="view.html", tables=[("time against kept", ["kept", "seconds"], [[32, 0.25]])],
    ).read_text()  # fmt: skip
    assert page.count("<img src='data:image/png;base64,") == 2
    assert "<iframe src='view.html'" in page
    assert page.index("data:image/png") < page.index("<details>") < page.index("<h2>Stages</h2>")
    table = page.index("<h2>time against kept</h2>")
    assert page.index("<h2>Stages</h2>") < table < page.index("</details>")
    assert "<th>kept</th><th>seconds</th></tr>\n<tr><td>32</td><td>0.25</td></tr>" in page


def test_a_cached_stage_is_drawn_with_its_seconds_when_it_ran():
    from hdt_pipeline.pipeline.report_plots import stage_seconds

    steps = {"summary": {"seconds": {"a": 1.0, "b": 2.0, "total": 3.5}}}
    assert stage_seconds({"status": "ran", "seconds": 4.0, **steps}) == 4.0
    assert stage_seconds({"status": "cached", "seconds": 0.0, "seconds_when_ran": 5.5}) == 5.5
    assert stage_seconds({"status": "cached", "seconds": 0.0, **steps}) == 3.0  # older state


def test_the_demo_reuses_its_fig7_curve_only_for_a_cached_analysis_of_the_same_stamp(
    tmp_path, monkeypatch
):
    from hdt_pipeline.analysis import kept_timing as timing_module
    from hdt_pipeline.pipeline import demo
    from hdt_pipeline.pipeline.config import load_pipeline

    measured = []

    def fake(store_path):
        measured.append(store_path)
        return {"conditions": 10, "kept": 4, "counts": [1, 2], "seconds": [0.1, len(measured)]}

    monkeypatch.setattr(timing_module, "time_against_kept", fake)
    plan = load_pipeline(demo.examples_dir() / demo.DEMO_PIPELINE, workdir=tmp_path)
    key = "towel/analyze"
    ran, cached = ({"stages": {key: {"status": s}}} for s in ("ran", "cached"))
    first, reused = demo.kept_timing(plan, ran, key, tmp_path / "s.hdt")
    assert not reused and first["seconds"] == [0.1, 1]
    assert demo.kept_timing(plan, cached, key, tmp_path / "s.hdt") == (first, True)
    assert demo.kept_timing(plan, ran, key, tmp_path / "s.hdt")[1] is False  # the stage reran
    saved = tmp_path / demo.KEPT_TIMING
    saved.write_text(saved.read_text().replace('"stamp": "', '"stamp": "other'))
    assert demo.kept_timing(plan, cached, key, tmp_path / "s.hdt")[0]["seconds"] == [0.1, 3]
    saved.write_text("not json")
    assert demo.kept_timing(plan, cached, key, tmp_path / "s.hdt")[1] is False
    assert len(measured) == 4
