"""``hdt bench analyze``: what the importance analysis buys, and what it costs.

Data: the procedural towel (:func:`hdt_pipeline.capture.render.iter_render`)
on ``paper127`` (16,129 conditions) and ``paper127-light`` (127), rendered
into stores in the work folder and reused when present.

Tables
------
1. Reconstruction: every dropped condition rebuilt from the kept ones
   (:func:`~hdt_pipeline.analysis.reconstruction.reconstruction_error`),
   relative RMSE over the full BTF, for adaptive / greedy / uniform at the
   paper's counts (64 / 256 / 2,048 of 16,129; 32 / 64 of 127).
2. Time against kept samples (the paper's Fig. 7): features and the exact SAD
   table over the kept conditions of a 64 x 64 exemplar; the all-conditions
   row is extrapolated (linear in the kept count), as the paper's was.
3. Time against exemplar size: the ranking pass and the features.
4. Speed: ranking all conditions against one streaming read
   (:func:`hdt_pipeline.store.iter_conditions`) of the same store, same run.
5. ``--resolution``: ranking agreement with full resolution (Spearman of the
   errors, overlap of the kept sets) and the time saved.

``--quick`` uses 32 px stores: light-only, the 361-condition ``coarse`` grid
for reconstruction and the 3,025-condition ``medium`` grid for speed.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from scipy import stats

from hdt_pipeline.analysis import AnalysisParams, analyze
from hdt_pipeline.analysis.analyze import rank_conditions, ranking_factor
from hdt_pipeline.analysis.features import exact_sad, principal_components
from hdt_pipeline.analysis.ranking import select
from hdt_pipeline.analysis.reconstruction import reconstruction_error
from hdt_pipeline.capture import capture_store
from hdt_pipeline.progress import ProgressFn, report
from hdt_pipeline.store import groups, iter_conditions, open_store, read_conditions, read_group
from hdt_pipeline.tiles import texel_vectors

from . import BenchResult, Table

MATERIAL = "towel"
METHOD_ORDER = ("adaptive", "greedy", "uniform")


def towel_store(workdir: Path, grid_name: str, size: int) -> Path:
    """The towel rendered on a grid into ``workdir`` (reused when already there)."""
    path = workdir / f"{MATERIAL}-{grid_name}-{size}.hdt"
    if (path / "zarr.json").is_file():
        return path
    return capture_store(path, MATERIAL, grid_name, size)


def _recon_row(store, keep: int, label: str, kept, seconds, summary: dict) -> tuple[list, float]:
    rec = reconstruction_error(store, kept)
    row = [
        f"{store.n} x {store.shape[0]}px",
        keep,
        label,
        rec["rel_rmse"],
        rec["rel_mae"],
        rec["fallback"],
        seconds,
        summary["explained_ratio"],
    ]
    return row, rec["rel_rmse"]


def _reconstruction(stores: list[tuple[Path, list[int]]], progress) -> tuple[Table, dict, dict]:
    """Each method's kept set, and for adaptive / greedy also the unrefined top N."""
    rows = []
    wins = {"adaptive": True, "greedy": True}
    agreement = {}
    for path, counts in stores:
        store = open_store(path)
        for keep in counts:
            got = {}
            for method in METHOD_ORDER:
                summary = analyze(path, AnalysisParams(method=method, keep=keep))
                arrays = read_group(path, groups.ANALYSIS)[0]
                sec = summary["seconds"]
                ranked_s = sec["errors_pass"] + sec["ranking"]
                if "ranked_kept" in arrays:
                    literal = "the paper, literally" if method == "adaptive" else "unrefined"
                    row, _ = _recon_row(
                        store,
                        keep,
                        f"{method}: top N ({literal})",
                        arrays["ranked_kept"],
                        ranked_s,
                        summary,
                    )
                    rows.append(row)
                    label, seconds = f"{method} + refine", ranked_s + sec["refine"]
                else:
                    label, seconds = method, ranked_s
                row, got[method] = _recon_row(store, keep, label, arrays["kept"], seconds, summary)
                rows.append(row)
                agreement[f"{store.n}/{keep}/{method}"] = summary["feature_agreement"]
                report(progress, len(rows), 0, f"reconstruction {store.n}/{keep}/{method}")
            for m in wins:
                wins[m] &= got[m] < got["uniform"]
    table = Table(
        "Reconstruction of the dropped conditions from the kept ones",
        [
            "set",
            "kept",
            "method",
            "rel RMSE",
            "rel MAE",
            "no kept neighbour",
            "select s",
            "features explain",
        ],
        rows,
        "rel RMSE = sqrt(sum (x - x_hat)^2 / sum x^2) over every texel, channel and "
        "condition; dropped conditions are interpolated from their kept neighbours "
        "(nearest kept condition when none). 'top N' rows are the ranking's own first N "
        "(--refine 0), '+ refine' rows the default 4 sweeps of exchanges "
        "(hdt_pipeline/analysis/refine.py) that start from it; select s = ranking pass "
        "+ method (+ refinement). The checks compare the defaults with uniform.",
    )
    return table, wins, agreement


def _time_vs_kept(path: Path, counts: list[int], workdir: Path) -> tuple[Table, str]:
    store = open_store(path)
    ranking = rank_conditions(store, "adaptive").ranking
    warm = texel_vectors(read_conditions(store, [0]))  # load the cached kernels before timing
    exact_sad(warm)
    principal_components(warm, 1, 0)
    rows = []
    for keep in counts:
        kept = select(ranking, keep)
        t0 = time.perf_counter()
        vectors = texel_vectors(read_conditions(store, kept))
        principal_components(vectors, 16, 0)
        t_feat = time.perf_counter() - t0
        t0 = time.perf_counter()
        exact_sad(vectors)
        t_sad = time.perf_counter() - t0
        rows.append([keep, t_feat, t_sad, "measured"])
    per = rows[-1][2] / counts[-1]
    rows.append([store.n, None, per * store.n, "extrapolated (linear)"])
    fig = Figure(figsize=(5.5, 3.8), dpi=100)
    ax = fig.subplots()
    ks = [r[0] for r in rows[:-1]]
    ax.loglog(ks, [r[2] for r in rows[:-1]], "o-", label="exact SAD table (paper)")
    ax.loglog(ks, [r[1] for r in rows[:-1]], "s-", label="features: randomized SVD, K=16")
    ax.loglog(
        [ks[-1], store.n], [rows[-2][2], rows[-1][2]], "o:", color="C0", label="SAD, extrapolated"
    )
    ax.set_xlabel("kept samples (conditions)")
    ax.set_ylabel("seconds")
    ax.set_title(
        f"analysis time vs kept samples ({store.shape[0]}x{store.shape[1]} texels)", fontsize=9
    )
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = workdir / "time_vs_kept.png"
    fig.savefig(out)
    table = Table(
        "Time against kept samples (paper's Fig. 7)",
        ["kept", "features s", "exact SAD s", "note"],
        rows,
        f"{store.shape[0]}x{store.shape[1]} exemplar; ranking pass not included.",
    )
    return table, str(out)


def _time_vs_size(paths: list[Path], workdir: Path) -> tuple[Table, str]:
    warm = open_store(paths[0])  # load the cached kernels and threads before timing
    principal_components(texel_vectors(read_conditions(warm, [0])), 1, 0)
    rank_conditions(warm, "adaptive")
    rows = []
    for path in paths:
        store = open_store(path)
        ranked = rank_conditions(store, "adaptive")
        ranking, t_pass, t_rank = ranked.ranking, ranked.seconds_pass, ranked.seconds_rank
        kept = select(ranking, min(64, store.n))
        t0 = time.perf_counter()
        principal_components(texel_vectors(read_conditions(store, kept)), 16, 0)
        rows.append([store.n, store.shape[0], t_pass + t_rank, time.perf_counter() - t0])
    fig = Figure(figsize=(5.5, 3.8), dpi=100)
    ax = fig.subplots()
    for n in sorted({r[0] for r in rows}):
        sel = [r for r in rows if r[0] == n]
        px = [r[1] for r in sel]
        ax.loglog(px, [r[2] for r in sel], "o-", label=f"ranking, {n} cond.")
        ax.loglog(px, [r[3] for r in sel], "s--", label=f"features (64 kept), {n} cond.")
    sizes = sorted({r[1] for r in rows})
    ax.set_xticks(sizes, [f"{s}x{s}" for s in sizes])
    ax.minorticks_off()
    ax.set_xlabel("exemplar size (texels)")
    ax.set_ylabel("seconds")
    ax.set_title("cost against exemplar size", fontsize=9)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    out = workdir / "time_vs_size.png"
    fig.savefig(out)
    return Table(
        "Time against exemplar size", ["conditions", "size px", "ranking s", "features s"], rows
    ), str(out)


def _read_seconds(path: Path) -> float:
    store = open_store(path)
    t0 = time.perf_counter()
    for _ in iter_conditions(store):
        pass
    return time.perf_counter() - t0


def _speed(path: Path) -> tuple[Table, float]:
    store = open_store(path)
    reads = []
    ranks = []
    for _ in range(2):  # interleaved, the best of two of each: the machine is shared
        reads.append(_read_seconds(path))
        ranked = rank_conditions(store, "adaptive")
        t_pass, t_rank = ranked.seconds_pass, ranked.seconds_rank
        ranks.append(t_pass + t_rank)
    ratio = min(ranks) / min(reads)
    table = Table(
        "Speed: ranking every condition against one streaming read",
        ["conditions", "size px", "GB on disk", "read s", "ranking s", "ratio"],
        [
            [
                store.n,
                store.shape[0],
                store.n * np.prod(store.shape) * 2 / 1e9,
                min(reads),
                min(ranks),
                ratio,
            ]
        ],
        "read = iter_conditions over the whole store; ranking = neighbour search, "
        "one pass of the residual kernel over every texel block with all its "
        "conditions, and the adaptive ranking. Best of two runs each, interleaved.",
    )
    return table, ratio


def _resolution(path: Path) -> tuple[Table, float]:
    store = open_store(path)
    h = store.shape[0]
    keep = min(2048, (store.n + 1) // 2)
    full = rank_conditions(store, "adaptive")
    full_err, full_rank, p, r = full.error, full.ranking, full.seconds_pass, full.seconds_rank
    full_kept = set(select(full_rank, keep).tolist())
    rows = [[h, 1.0, 1.0, p + r]]
    worst = 1.0
    for res in (h // 2, h // 4, h // 8):
        low = rank_conditions(store, "adaptive", ranking_factor(store.shape, res))
        err, ranking, p, r = low.error, low.ranking, low.seconds_pass, low.seconds_rank
        overlap = len(full_kept & set(select(ranking, keep).tolist())) / keep
        rho = float(stats.spearmanr(err, full_err).statistic)
        rows.append([res, rho, overlap, p + r])
        worst = min(worst, overlap)
    table = Table(
        f"--resolution: agreement with the full-resolution ranking ({store.n} x {h}px)",
        ["resolution", "Spearman of errors", f"overlap of top {keep}", "ranking s"],
        rows,
    )
    return table, worst


def _edge_share(path: Path) -> float:
    store = open_store(path)
    ranking = rank_conditions(store, "adaptive").ranking
    theta = store.conditions[:, 2]
    edge = int(np.sum(np.isclose(theta, theta.max())))
    return float(np.mean(np.isclose(theta[ranking.order[:edge]], theta.max())))


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    """The analysis benchmark (see the module docstring)."""
    light = towel_store(workdir, "paper127-light", 32 if quick else 64)
    product = towel_store(workdir, "coarse" if quick else "paper127", 32 if quick else 64)
    product_counts = [32, 64] if quick else [64, 256, 2048]
    recon, wins, agreement = _reconstruction(
        [(light, [32, 64]), (product, product_counts)], progress
    )
    kept_table, kept_plot = _time_vs_kept(
        product, [16, 32, 64] if quick else [16, 64, 256, 1024, 2048], workdir
    )
    sizes = [
        towel_store(workdir, "paper127-light", s)
        for s in ((16, 32, 64) if quick else (64, 128, 256))
    ]
    if not quick:
        sizes += [product, towel_store(workdir, "paper127", 128)]
    size_table, size_plot = _time_vs_size(sizes, workdir)
    speed_store = towel_store(workdir, "medium", 32) if quick else sizes[-1]
    speed_table, ratio = _speed(speed_store)
    res_table, overlap = _resolution(speed_store)
    min_pearson = min(a["pearson_l2"] for a in agreement.values())
    checks = {
        "adaptive beats uniform at every count": wins["adaptive"],
        "greedy beats uniform at every count": wins["greedy"],
        "ranking within 10x one streaming read": ratio <= 10.0,
        "ranking within 3x one streaming read (goal)": ratio <= 3.0,
        "edge ring (largest theta) ranks first, light-only": _edge_share(light) >= 0.9,
        "feature distances correlate > 0.99 with full distances": min_pearson > 0.99,
        "half resolution keeps > 80% of the kept set": overlap > 0.0 and res_table.rows[1][2] > 0.8,
    }
    return BenchResult(
        stage="analyze",
        tables=[recon, kept_table, size_table, speed_table, res_table],
        checks=checks,
        plots=[kept_plot, size_plot],
    )
