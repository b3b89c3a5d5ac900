"""Importance analysis, part 2: the stage on small synthetic stores, features, the CLI."""

from __future__ import annotations

import importlib
import json

import numpy as np
import pytest
from conftest import thread_env

from hdt_pipeline.analysis import AnalysisParams, analyze
from hdt_pipeline.analysis.features import distance_agreement, principal_components
from hdt_pipeline.analysis.reconstruction import reconstruction_error
from hdt_pipeline.capture import store_from_texels
from hdt_pipeline.cli.main import main
from hdt_pipeline.errors import ParameterError
from hdt_pipeline.grids import grid, to_vector
from hdt_pipeline.schemas import validate
from hdt_pipeline.store import check_store, has_group, open_store, read_group

stage = importlib.import_module("hdt_pipeline.analysis.analyze")


def shaded(grid_name, size, seed=0, channels=3):
    """A smooth BTF: a random texture under Lambert shading plus a soft highlight."""
    g = grid(grid_name)
    rng = np.random.default_rng(seed)
    tex = rng.random((size, size, channels)).astype(np.float32)
    bump = rng.random((size, size, 1)).astype(np.float32)
    c = g.conditions
    light = to_vector(c[:, 2], c[:, 3])
    half = light + to_vector(c[:, 0], c[:, 1])
    half /= np.linalg.norm(half, axis=1, keepdims=True)
    return (
        light[:, 2, None, None, None] * tex[None]
        + 0.3 * (half[:, 2] ** 8)[:, None, None, None] * bump[None]
    ).astype(np.float32)


@pytest.fixture
def light_store(tmp_path):
    return store_from_texels(tmp_path / "light.hdt", "paper127-light", shaded("paper127-light", 16))


# --------------------------------------------------------------------------- what the ranking finds
def test_ranking_finds_the_only_conditions_that_vary(tmp_path, rng):
    g = grid("paper127-light")
    images = np.full((g.n, 8, 8, 3), 0.5, np.float32)
    special = [
        g.find(0, 0, np.radians(t), np.radians(p))
        for t, p in [(20, 40), (40, 200), (50, 100), (30, 300)]
    ]
    for s in special:
        images[s] += rng.random((8, 8, 3), dtype=np.float32)
    store = store_from_texels(tmp_path / "spikes.hdt", "paper127-light", images)
    analyze(store, AnalysisParams(method="adaptive", keep=4, features=2, refine=0))
    arrays, attrs = read_group(store, "analysis")
    assert sorted(arrays["ranking"][:4].tolist()) == sorted(special)
    assert sorted(arrays["kept"].tolist()) == sorted(special)
    assert attrs["kept"] == arrays["kept"].tolist()
    # greedy: once only spikes and flat conditions remain, a flat condition and a
    # spike reproduce each other equally badly, so it may keep a flat neighbour in
    # a spike's place; all spikes are still among its first 2 x 4
    analyze(store, AnalysisParams(method="greedy", keep=8, features=2, refine=0))
    assert set(special) <= set(read_group(store, "analysis")[0]["kept"].tolist())


def test_edge_conditions_rank_high(light_store):
    analyze(light_store, AnalysisParams(method="adaptive", keep=64))
    arrays, _ = read_group(light_store, "analysis")
    g = grid("paper127-light")
    theta = np.round(np.degrees(g.conditions[arrays["ranking"], 2]))
    # the whole outer ring first (nothing beyond it), with only the pole, the highlight's
    # peak under a light at the normal, among them
    assert np.sum(theta[:19] == 70) == 18 and set(theta[:19]) <= {0.0, 70.0}
    edge = g.conditions[:, 2] == g.conditions[:, 2].max()
    assert arrays["error"][edge].min() > np.median(arrays["error"][~edge])


def test_greedy_beats_uniform_on_a_smooth_btf(light_store):
    store = open_store(light_store)
    got = {}
    for method in ("greedy", "uniform"):
        analyze(light_store, AnalysisParams(method=method, keep=64, features=4))
        kept = read_group(light_store, "analysis")[0]["kept"]
        got[method] = reconstruction_error(store, kept)["rel_rmse"]
    assert 0 < got["greedy"] < got["uniform"]
    all_kept = reconstruction_error(store, np.arange(store.n))
    assert all_kept["rel_rmse"] == 0.0 and all_kept["fallback"] == 0.0


# --------------------------------------------------------------------------- the written group
def test_group_arrays_attrs_and_picture(tmp_path):
    store = store_from_texels(tmp_path / "s.hdt", "coarse", shaded("coarse", 16))
    summary = analyze(store, AnalysisParams(method="greedy", keep=40, features=6))
    arrays, attrs = read_group(store, "analysis")
    n = grid("coarse").n
    assert sorted(arrays["ranking"].tolist()) == list(range(n))
    assert arrays["ranked_kept"].tolist() == sorted(arrays["ranking"][:40].tolist())
    assert arrays["kept"].size == 40 and np.all(np.diff(arrays["kept"]) > 0)
    assert attrs["refine"]["sweeps"] >= 1
    assert attrs["refine"]["residual_after"] <= attrs["refine"]["residual_before"]
    assert arrays["error"].dtype == np.float64 and arrays["error"].shape == (n,)
    assert arrays["features"].dtype == np.float32 and arrays["features"].shape == (16, 16, 6)
    assert arrays["components"].shape == (6, 40 * 3) and arrays["mean"].shape == (120,)
    assert np.isinf(arrays["drop_error"]).sum() == 1
    validate(attrs, "analysis", "analysis")
    assert attrs["provenance"]["inputs"]["store"] == stage.store_hash(open_store(store))
    assert attrs["keep"] == summary["kept"] == 40
    assert summary["explained_ratio"] == pytest.approx(attrs["explained_ratio"], abs=1e-6)
    png = (store / "analysis" / "importance.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert [f for f in check_store(store) if f.level == "error"] == []


def independent_dropped_error(store_path, kept) -> float:
    """Plain numpy: every dropped condition rebuilt from the kept ones with the analysis's
    neighbour weights, relative RMSE over the dropped conditions at full resolution."""
    from hdt_pipeline.analysis.interpolation import Neighbourhood
    from hdt_pipeline.store import read_conditions

    st = open_store(store_path)
    x = read_conditions(st, np.arange(st.n)).astype(np.float64)
    alive = np.zeros(st.n, bool)
    alive[kept] = True
    dropped = np.flatnonzero(~alive)
    sup = Neighbourhood.from_grid(st.grid).supports(alive, dropped)
    num = den = 0.0
    for c in dropped:
        lo, hi = sup.indptr[c], sup.indptr[c + 1]
        rebuilt = np.tensordot(sup.weight[lo:hi].astype(np.float64), x[sup.nbr[lo:hi]], 1)
        num += np.sum((x[c] - rebuilt) ** 2)
        den += np.sum(x[c] ** 2)
    return float(np.sqrt(num / den)) if dropped.size else 0.0


@pytest.fixture(scope="module")
def budget_stores(tmp_path_factory):
    from hdt_pipeline.capture import capture_store

    d = tmp_path_factory.mktemp("budget")
    return {m: capture_store(d / f"{m}.hdt", m, "coarse", 16) for m in ("towel", "lacquer")}


@pytest.mark.parametrize("material", ["towel", "lacquer"])
def test_max_error_is_the_measured_error_of_the_dropped_conditions(budget_stores, material):
    store = budget_stores[material]
    counts = []
    for budget in (0.03, 0.08, 0.2):
        summary = analyze(store, AnalysisParams(method="adaptive", max_error=budget, features=2))
        arrays, attrs = read_group(store, "analysis")
        measured = independent_dropped_error(store, arrays["kept"])
        assert measured <= budget
        assert attrs["budget"]["rel_rmse"] == pytest.approx(measured, rel=1e-3, abs=1e-6)
        assert summary["budget"] == attrs["budget"] and summary["kept"] == arrays["kept"].size
        counts.append(arrays["kept"].size)
    assert counts[0] > counts[1] > counts[2] >= 1  # a looser budget keeps fewer
    assert counts[0] < open_store(store).n  # and a budget drops something


def test_max_error_grows_the_set_until_the_full_resolution_error_holds(budget_stores):
    """Ranked at 4 px, where rebuilding looks easier than at 16 px: the verification at
    full resolution adds conditions until the budget holds there."""
    store = budget_stores["towel"]
    analyze(store, AnalysisParams(method="uniform", max_error=0.05, resolution=4, features=2))
    arrays, attrs = read_group(store, "analysis")
    assert independent_dropped_error(store, arrays["kept"]) <= 0.05
    assert attrs["budget"]["bisection_passes"] > 0


def test_resolution_ranks_like_full_when_the_texture_is_blocky(tmp_path):
    coarse = shaded("paper127-light", 4)
    blocky = np.repeat(np.repeat(coarse, 4, axis=1), 4, axis=2)  # 16x16, constant 4x4 boxes
    store = store_from_texels(tmp_path / "b.hdt", "paper127-light", blocky)
    analyze(store, AnalysisParams(keep=20))
    full = read_group(store, "analysis")[0]
    analyze(store, AnalysisParams(keep=20, resolution=4))
    low, attrs = read_group(store, "analysis")
    assert attrs["resolution"] == 4
    assert np.allclose(low["error"], full["error"], rtol=1e-4)
    assert np.array_equal(low["kept"], full["kept"])


# --------------------------------------------------------------------------- features
@pytest.mark.parametrize("dim", [40, 1500])  # exact and randomized projections
def test_features_preserve_distances(dim, rng):
    T, rank = 3000, 6
    basis = rng.standard_normal((rank, dim)).astype(np.float32)
    vectors = (rng.standard_normal((T, rank)).astype(np.float32) * [8, 6, 5, 4, 3, 2]) @ basis
    vectors += 0.01 * rng.standard_normal((T, dim)).astype(np.float32)
    proj = principal_components(vectors, 8, seed=3)
    assert proj.method == ("exact" if dim <= 1024 else "randomized")
    assert proj.explained_ratio > 0.999
    agree = distance_agreement(vectors, proj.features, 5000, seed=1)
    # stated tolerance: feature distances within 2 % of full distances for 95 % of pairs
    assert agree["rel_error_p95"] < 0.02 and agree["pearson_l2"] > 0.999
    # orthonormal components, distances never exceed the full ones (a projection)
    assert np.allclose(proj.components @ proj.components.T, np.eye(8), atol=1e-4)
    few = principal_components(vectors, 2, seed=3)
    worse = distance_agreement(vectors, few.features, 5000, seed=1)
    assert worse["rel_error_median"] > agree["rel_error_median"]


def test_exact_sad_table_and_its_agreement(light_store):
    summary = analyze(light_store, AnalysisParams(keep=16, features=8, exact_sad=True))
    arrays, attrs = read_group(light_store, "analysis")
    kept = arrays["kept"]
    texels = open_store(light_store).texels()[...].astype(np.float32)[kept]
    vec = np.transpose(texels, (1, 2, 0, 3)).reshape(256, -1)
    a, b = 3, 200
    assert arrays["sad"].shape == (256, 256)
    assert arrays["sad"][a, b] == pytest.approx(np.abs(vec[a] - vec[b]).sum(), rel=1e-5)
    agree = attrs["sad_agreement"]
    assert agree["pearson"] > 0.9 and 1.0 <= agree["nn_sad_ratio"] < 1.5
    assert summary["sad_agreement"] == agree


# --------------------------------------------------------------------------- determinism, errors
def test_same_bytes_at_any_thread_count(tmp_path, hdt):
    images = shaded("coarse", 16)
    outputs = []
    for threads in ("1", "2"):
        (tmp_path / threads).mkdir()
        store = store_from_texels(tmp_path / threads / "s.hdt", "coarse", images)
        proc = hdt(
            "analyze",
            store,
            "--method",
            "greedy",
            "--keep",
            "50",
            "--json",
            env=thread_env(threads),
        )
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout)["kept"] == 50
        group = store / "analysis"
        outputs.append(
            {
                p.relative_to(group).as_posix(): p.read_bytes()
                for p in sorted(group.rglob("*"))
                if p.is_file()
            }
        )
    assert outputs[0] == outputs[1]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--keep", "128"], "--keep"),
        (["--keep", "0"], "--keep"),
        (["--keep", "4", "--max-error", "0.1"], "not allowed with"),
        (["--resolution", "5"], "--resolution"),
        (["--max-error", "1.5"], "--max-error"),
        (["--method", "best"], "--method: expected one of adaptive, greedy, uniform"),
        (["--features", "0"], "--features"),
        (["--refine", "-1"], "--refine"),
    ],
)
def test_cli_bad_arguments_exit_2_and_write_nothing(light_store, capsys, args, needle):
    with pytest.raises(SystemExit) if needle == "not allowed with" else _no_exit():
        assert main(["analyze", str(light_store), *args]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not has_group(light_store, "analysis")


class _no_exit:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_cli_missing_store_and_summary(tmp_path, light_store, capsys):
    assert main(["analyze", str(tmp_path / "none.hdt")]) == 2
    assert "not an hdt store" in capsys.readouterr().err
    assert main(["analyze", str(light_store), "--keep", "20", "--features", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["kept"] == 20 and out["features"] == 3 and len(out["explained_variance"]) == 3
    assert set(out["seconds"]) >= {"errors_pass", "ranking", "refine", "features", "total"}
    assert main(["analyze", str(light_store), "--keep", "20", "--refine", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["refine"] is None and "refine" not in out["seconds"]
    assert "ranked_kept" not in read_group(light_store, "analysis")[0]


def test_limits_are_parameter_errors(tmp_path, light_store, monkeypatch):
    big = store_from_texels(tmp_path / "big.hdt", "coarse-light", shaded("coarse-light", 128))
    with pytest.raises(ParameterError, match="64x64"):
        analyze(big, AnalysisParams(exact_sad=True))
    monkeypatch.setattr(stage, "GREEDY_MAX_BYTES", 1000)
    with pytest.raises(ParameterError, match=r"^resolution: "):
        analyze(light_store, AnalysisParams(method="greedy"))
    assert not has_group(light_store, "analysis") and not has_group(big, "analysis")
