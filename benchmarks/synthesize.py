"""Benchmark of ``hdt synthesize``: quality per method and material, Fig. 10(c), speed, a peer.

Sizes are those of :data:`FULL` (``--quick``: :data:`QUICK`, a smoke run whose
small exemplars say little about quality).

Parts (:data:`PARTS`; ``HDT_BENCH_SYNTHESIS=photos,speed`` runs some, and
``HDT_BENCH_SEEDS=N`` caps every seed count):

Real photographs (``photos``)
    Every method and the peer on 128 x 128 crops of real photographs, 512 x 512
    tiles, tuning and held-out sets reported apart, with the perceptual
    statistic and visible repetition: :mod:`benchmarks.synthesis_photos`.

Methods x materials
    ``towel`` (macro floral print on terry loops) and ``weave`` (fine regular
    threads) from the procedural capture, on the ``coarse`` grid (361
    conditions) at 128 x 128, and the four real single-condition grey
    exemplars of Portilla & Simoncelli (256 x 256). Each store is analysed with
    ``hdt analyze`` defaults (16 features); every method synthesizes a 384 x 384
    tile with six seeds (three left pixel against quilting on the weave's seam
    error to the luck of the draw), patch = exemplar / 4, overlap = patch / 3;
    the table gives the mean of the metrics of :mod:`hdt_pipeline.synthesis.metrics`
    (0 = perfect), plus one row for a pixel configuration with a deeper pyramid
    and larger neighbourhoods (:data:`PIXEL_PLUS`). Checks: on the towel quilt
    and hybrid beat pixel on (a)-(c) (the paper's claim); on every material the
    default method is within one standard error of the best method on each of
    (a)-(c). The former weave claim (pixel not worse than quilting) is withdrawn:
    the measurements showed pixel's restart copies, chosen at the coarsest level,
    are blind to the weave's fine noise; its row stays in the table.

Fig. 10(c)
    ``towel`` on the paper's full grid (127 x 127 = 16,129 conditions) at
    64 x 64. Analyses keeping 16,129 / 2,048 / 256 conditions each feed the
    synthesis, by every method, of a 128 x 128 tile with the same 96 seeds (32 left the
    standard error of a difference at ~3 %, too close to the 5 % tolerance); every
    tile is scored on the full BTF (the same seeded sample of 128 conditions
    for all), reported as mean +- standard error over the seeds. Target: every
    metric at 256 within 5 % of 16,129.

Speed
    512 x 512 tiles from a 128 x 128 towel exemplar, 16 features, warm
    (kernels compiled and cached), best of two. Target: quilt and hybrid at
    most 2 s. Peers in the same run: Harrison's Resynthesizer (the GIMP texture
    synthesizer, C library; ``resynthesizer`` on PyPI, in the ``bench`` extra) and,
    when it is on ``PATH``, Embark's ``texture-synthesis-cli``, on a single-condition 8-bit
    RGB job from the same exemplar (condition 0), compared with our quilt and
    hybrid on the same pixels (3 features). Resynthesizer fills masked pixels
    from the unmasked ones of one image, so it runs on a canvas with the
    exemplar in a corner and the rest of it to fill (more pixels than the tile,
    reported). Its seam error uses the source map recovered from its output (it
    copies exemplar pixels): for each output pixel the exemplar pixel of the
    same colour that best agrees with the neighbours, which favours the peer.
    Then the default method on every real photograph of the ``photos`` part,
    512 x 512 from its 128 x 128 crop, seeds 0 and 1, best of two, on the threads
    numba has: target at most 2 s each (#21; :func:`~.synthesis_photos.speed_table`).
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from hdt_pipeline.capture import capture_store, store_from_texels
from hdt_pipeline.contact_sheet import contact_sheet
from hdt_pipeline.errors import ParameterError
from hdt_pipeline.images import read_image
from hdt_pipeline.progress import ProgressFn, report
from hdt_pipeline.store import open_store, read_conditions
from hdt_pipeline.synthesis import SynthesisParams
from hdt_pipeline.synthesis.features import load_features
from hdt_pipeline.synthesis.metrics import score, score_vectors
from hdt_pipeline.synthesis.sheet import synthesis_sheet
from hdt_pipeline.synthesis.synthesize import synthesize_map
from hdt_pipeline.tiles import gather

from . import BenchResult, Table, best_time
from .synthesis_peers import (
    linear,
    recover_source_map,
    run_resynthesizer,
    run_texture_synthesis,
    srgb8,
)
from .synthesis_photos import CROP as PHOTO_CROP
from .synthesis_photos import TILE as PHOTO_TILE
from .synthesis_photos import photos_table
from .synthesis_photos import speed_table as photos_speed_table

METHODS = ("pixel", "quilt", "hybrid", "optimize")
METRICS = ("patch_coherence", "seam_error", "structure")
#: The methods table also reports (d), which the issue's checks do not use.
REPORTED = (*METRICS, "repetition")
REAL = ("metal", "nuts", "reptil_skin", "text")
#: Folder of the real exemplars, in the repo (``benchmarks/data/``, with sources and licence).
REAL_DIR = Path(__file__).resolve().parent / "data" / "portilla_simoncelli"
SPEED_TARGET_S = 2.0
FIG10_TOLERANCE = 0.05
#: Conditions the methods table scores on (seeded sample); Fig. 10(c) uses more.
METRIC_CONDITIONS = 32
FIG10_CONDITIONS = 128


@dataclasses.dataclass(frozen=True)
class Sizes:
    """What a full and a ``--quick`` run synthesize."""

    grid: str  # grid of the towel/weave stores of the methods table
    exemplar: int  # their size
    real: int  # crop of the real exemplars
    tile: int  # tile of the methods table
    seeds: int  # seeds averaged in the methods table
    peer_tile: int  # tile of the single-condition job against the peers
    fig_grid: str  # Fig. 10(c): store grid, exemplar, tile, patch, overlap, seeds
    fig_exemplar: int
    fig_tile: int
    fig_patch: int
    fig_seeds: int
    photo_seeds: int  # seeds per method on each real photograph

    @property
    def patch(self) -> int:
        """Patch of the methods table: a quarter of the exemplar (32 at 128)."""
        return self.exemplar // 4


FULL = Sizes("coarse", 128, 256, 384, 6, 512, "paper127", 64, 128, 16, 96, 3)
QUICK = Sizes("coarse-light", 64, 64, 128, 1, 256, "coarse", 32, 64, 12, 2, 1)
#: Environment variable capping every seed count (a shorter full run; the titles say so).
SEEDS_ENV = "HDT_BENCH_SEEDS"
#: The benchmark's parts, in the order they run; ``HDT_BENCH_SYNTHESIS`` picks some.
PARTS = ("photos", "methods", "fig10c", "speed")
PARTS_ENV = "HDT_BENCH_SYNTHESIS"
#: Extra row of the methods table: pixel with a deeper pyramid and larger neighbourhoods.
PIXEL_PLUS = {"levels": 4, "radius": 3}


# --------------------------------------------------------------------------- stores
def image_store(path: Path, image: np.ndarray, name: str) -> Path:
    """A single-condition store (view and light at the normal) of one image (H, W, C)."""
    return store_from_texels(
        path, np.zeros((1, 4)), image[None], source={"kind": "image", "name": name}
    )


def analysed(store: Path, keep: int | None = None) -> Path:
    """Run ``hdt analyze`` (16 features; ``keep`` conditions or its default) on a store."""
    from hdt_pipeline.analysis import AnalysisParams, analyze

    analyze(store, AnalysisParams(keep=keep, features=16))
    return store


def _real_image(name: str, size: int) -> np.ndarray:
    return read_image(REAL_DIR / f"{name}.pgm")[:size, :size]


# --------------------------------------------------------------------------- helpers
def _run_methods(
    store: Path,
    size: int,
    seeds: int,
    patch: int,
    configs: dict[str, dict],
    conditions: int = METRIC_CONDITIONS,
) -> dict[str, dict]:
    """Mean metrics and synthesis time per configuration (label -> params) over seeds.

    Seeds 0 .. seeds - 1; overlap = patch / 3; every tile is scored on the same
    seeded sample of ``conditions`` conditions of the store.
    """
    st = open_store(store)
    feats, _ = load_features(store, st.shape[:2])
    out = {}
    for label, extra in configs.items():
        rows = []
        for seed in range(seeds):
            p = SynthesisParams(
                width=size, height=size, seed=seed, patch=patch, overlap=patch // 3, **extra
            )
            t0 = time.perf_counter()
            smap = synthesize_map(feats, p)
            dt = time.perf_counter() - t0
            rows.append({**score(st, smap, False, conditions), "time_s": dt, "smap": smap})
        out[label] = {k: float(np.mean([r[k] for r in rows])) for k in (*REPORTED, "time_s")}
        for k in METRICS:  # standard error of the mean over the seeds
            out[label][f"{k}_sem"] = (
                float(np.std([r[k] for r in rows], ddof=1) / np.sqrt(seeds)) if seeds > 1 else 0.0
            )
        out[label]["smap"] = rows[0]["smap"]
    return out


def _configs(*methods: str) -> dict[str, dict]:
    return {m: {"method": m} for m in methods}


def _beats(a: dict, b: dict) -> bool:
    return all(a[m] < b[m] for m in METRICS)


def _within_one_se_of_best(res: dict[str, dict], default: str) -> list[str]:
    """Metrics on which the default method is more than one standard error behind the best.

    The standard error is that of the difference of the two means over the seeds
    (``sqrt(sem_default^2 + sem_best^2)``); the best is taken among :data:`METHODS`.
    """
    behind = []
    for m in METRICS:
        best = min(METHODS, key=lambda k: res[k][m])
        se = float(np.hypot(res[default][f"{m}_sem"], res[best][f"{m}_sem"]))
        if res[default][m] - res[best][m] > se:
            behind.append(f"{m} (best: {best})")
    return behind


def _row(label: str, method: str, r: dict, seeds: int) -> list:
    """A methods-table row: (a)-(c) as mean +- standard error over the seeds, (d), time."""
    spread = [f"{r[m]:.5f}" + (f" +- {r[m + '_sem']:.5f}" if seeds > 1 else "") for m in METRICS]
    return [label, method, *spread, round(r["repetition"], 4), round(r["time_s"], 3)]


# --------------------------------------------------------------------------- tables
def methods_table(sz: Sizes, workdir: Path, progress: ProgressFn | None):
    """Methods x materials; returns (table, checks, plots, towel store)."""
    rows, checks, plots = [], {}, []
    results = {}
    configs = {**_configs(*METHODS), "pixel, 4 levels, 7x7": {"method": "pixel", **PIXEL_PLUS}}
    stores = {m: workdir / f"{m}.hdt" for m in ("towel", "weave")}
    jobs = [*stores, *REAL]
    for i, name in enumerate(jobs):
        report(progress, i, len(jobs), f"methods x materials: {name}")
        if name in stores:
            store = analysed(capture_store(stores[name], name, sz.grid, sz.exemplar))
        elif REAL_DIR.is_dir():
            image = _real_image(name, sz.real)
            store = analysed(image_store(workdir / f"{name}.hdt", image, name))
        else:
            rows.append([name, "-", "exemplar not found", "", "", "", ""])
            continue
        patch = open_store(store).shape[0] // 4
        res = _run_methods(store, sz.tile, sz.seeds, patch, configs)
        results[name] = res
        rows += [_row(name, label, r, sz.seeds) for label, r in res.items()]
        if name == "towel":
            for method in METHODS:
                sheet = workdir / f"towel_{method}.png"
                title = f"towel: {method} {sz.tile}x{sz.tile} from {sz.exemplar}x{sz.exemplar}"
                synthesis_sheet(open_store(store), res[method]["smap"], sheet, title)
                plots.append(str(sheet))
    towel = results["towel"]
    checks["towel: quilt beats pixel on (a), (b) and (c)"] = _beats(towel["quilt"], towel["pixel"])
    checks["towel: hybrid beats pixel on (a), (b) and (c)"] = _beats(
        towel["hybrid"], towel["pixel"]
    )
    default = SynthesisParams().method
    for name, res in results.items():
        behind = _within_one_se_of_best(res, default)
        label = f"{name}: the default ({default}) within one standard error of the best on (a)-(c)"
        checks[label + (f"; behind on {', '.join(behind)}" if behind else "")] = not behind
    table = Table(
        title=f"Synthesis quality: methods x materials ({sz.tile}x{sz.tile} tiles, mean "
        + (f"+- standard error over {sz.seeds} seeds" if sz.seeds > 1 else "of 1 seed")
        + "; 0 = perfect)",
        columns=[
            "material",
            "method",
            "(a) patch coherence",
            "(b) seam error",
            "(c) structure",
            "(d) repetition",
            "synthesis s",
        ],
        rows=rows,
        note=f"towel/weave: procedural capture on grid {sz.grid}, {sz.exemplar}x{sz.exemplar}, "
        f"metrics on up to {METRIC_CONDITIONS} conditions; real exemplars: single grey condition, "
        f"{sz.real}x{sz.real}. Default parameters except patch = exemplar / 4, overlap = "
        "patch / 3. The last pixel row of each material has a deeper pyramid and larger "
        "neighbourhoods (4 levels, 7x7); the checks use the defaults and (a)-(c). "
        "(d) repetition: fraction of the tile in verbatim exemplar copies larger than a "
        "quarter of the exemplar (not a quality target, it shows what (a)-(c) reward). "
        "Contact sheets: towel_*.png.",
    )
    return table, checks, plots, stores["towel"]


def fig10c_table(sz: Sizes, workdir: Path, progress: ProgressFn | None):
    """Every method's synthesis from analyses keeping fewer and fewer conditions."""
    store = capture_store(workdir / "fig10c.hdt", "towel", sz.fig_grid, sz.fig_exemplar)
    n = open_store(store).n
    keeps = [n, round(n * 2048 / 16129), round(n * 256 / 16129)]
    means: dict[str, list[dict]] = {m: [] for m in METHODS}
    analysis_s = []
    for i, keep in enumerate(keeps):
        report(progress, i, len(keeps), f"fig 10(c): keep {keep}")
        t0 = time.perf_counter()
        analysed(store, keep)
        analysis_s.append(round(time.perf_counter() - t0, 1))
        res = _run_methods(
            store, sz.fig_tile, sz.fig_seeds, sz.fig_patch, _configs(*METHODS), FIG10_CONDITIONS
        )
        for method in METHODS:
            means[method].append(res[method])
    rows, checks = [], {}
    label = f"{keeps[2]} vs {keeps[0]}: relative difference +- its standard error (+ = worse)"
    for method in METHODS:
        for keep, r, t_an in zip(keeps, means[method], analysis_s, strict=True):
            rows.append(
                [method, keep, *(f"{r[m]:.5f} +- {r[m + '_sem']:.5f}" for m in METRICS), t_an]
            )
        full, few = means[method][0], means[method][2]
        base = {m: max(full[m], 1e-12) for m in METRICS}
        signed = {m: (few[m] - full[m]) / base[m] for m in METRICS}
        # standard error of the difference of two independent means, relative
        diff_se = {m: float(np.hypot(full[m + "_sem"], few[m + "_sem"])) / base[m] for m in METRICS}
        rows.append(
            [method, label, *(f"{signed[m]:+.1%} +- {diff_se[m]:.1%}" for m in METRICS), ""]
        )
        for m in METRICS:
            checks[f"fig 10(c), {method}: {keeps[2]} kept within 5 % of {keeps[0]} on {m}"] = (
                abs(signed[m]) <= FIG10_TOLERANCE
            )
    table = Table(
        title=f"Fig. 10(c): synthesis from analyses keeping {keeps[0]:,} / {keeps[1]:,} / "
        f"{keeps[2]:,} conditions, scored on the full BTF",
        columns=[
            "method",
            "kept",
            "(a) patch coherence",
            "(b) seam error",
            "(c) structure",
            "analysis s",
        ],
        rows=rows,
        note=f"towel on grid {sz.fig_grid} ({n} conditions) at {sz.fig_exemplar}x"
        f"{sz.fig_exemplar}; {sz.fig_tile}x{sz.fig_tile} tiles, patch {sz.fig_patch}, overlap "
        f"{sz.fig_patch // 3}, otherwise default parameters; mean +- standard error over seeds "
        f"0..{sz.fig_seeds - 1} (the same seeds for every analysis and method); every tile scored "
        f"on the same seeded sample of {FIG10_CONDITIONS} conditions of the full store. Different "
        "features change which patches are drawn, so a difference within about two of its "
        "standard errors is seed noise, not an effect of the analysis.",
    )
    return table, checks


def speed_table(sz: Sizes, towel: Path, workdir: Path, progress: ProgressFn | None):
    """512x512 from a 128x128 towel, and the single-condition RGB job against peers."""
    if open_store(towel).shape[0] != 128:
        towel = analysed(capture_store(workdir / "towel128.hdt", "towel", sz.grid, 128))
    st = open_store(towel)
    feats, _ = load_features(towel, st.shape[:2])
    rows, checks = [], {}
    for method in METHODS:  # load the cached kernels before timing
        synthesize_map(feats, SynthesisParams(width=40, height=40, method=method, patch=12))
    repeats = 1 if sz is QUICK else 2
    for i, method in enumerate(METHODS):
        report(progress, i, len(METHODS), f"speed: {method}")
        p = SynthesisParams(width=512, height=512, method=method, seed=0)
        best = best_time(lambda p=p: synthesize_map(feats, p), repeats)
        job = f"BTF, {st.n} conditions, K={feats.shape[2]}"
        rows.append([f"ours: {method}", job, round(best, 3), "", "", ""])
        if method != "pixel":
            checks[f"speed: {method} 512x512 from 128x128 in <= {SPEED_TARGET_S} s"] = (
                best <= SPEED_TARGET_S
            )
    peer_rows, peer_checks, plots = peer_comparison(st, sz, workdir, progress)
    rows += peer_rows
    checks.update(peer_checks)
    t = sz.peer_tile
    table = Table(
        title=f"Speed: 512x512 tiles from a 128x128 exemplar (warm, best of {repeats}); "
        f"single-condition RGB job ({t}x{t}) against peers",
        columns=[
            "synthesizer",
            "job",
            "seconds",
            "(a) patch coherence",
            "(b) seam error",
            "(c) structure",
        ],
        rows=rows,
        note="Peer rows run the same 128x128 8-bit sRGB exemplar (towel, condition 0); our rows "
        f"for that job match on its 3 colour channels. Resynthesizer fills a {t}x{t + 128} "
        f"canvas (the tile plus the rest of the exemplar's band: "
        f"{(t * (t + 128) - 128**2) / t**2 - 1:.0%} more pixels).",
    )
    return table, checks, plots


def _timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


# --------------------------------------------------------------------------- peers
def peer_comparison(towel, sz: Sizes, workdir: Path, progress: ProgressFn | None):
    """Our quilt/hybrid and the peers on one 8-bit RGB condition."""
    size = sz.peer_tile
    ex8 = srgb8(read_conditions(towel, 0))
    ex_lin = linear(ex8)
    store = analysed(image_store(workdir / "peer_rgb.hdt", ex_lin, "towel condition 0"))
    feats, _ = load_features(store, ex_lin.shape[:2])
    rows, checks, tiles = [], {}, {"exemplar": ex_lin}
    ours = {}
    for method in ("quilt", "hybrid"):
        report(progress, 0, 1, f"peer job: ours {method}")
        p = SynthesisParams(width=size, height=size, method=method, seed=0)
        smap, dt = _timed(synthesize_map, feats, p)
        m = score_vectors(ex_lin, smap, False)
        ours[method] = dt
        tiles[method] = gather(ex_lin, smap)
        rows.append(
            [f"ours: {method}", "RGB 1 condition", round(dt, 3), *(round(m[k], 5) for k in METRICS)]
        )
    peers = {
        "Resynthesizer 1.2 (pip)": lambda: run_resynthesizer(ex8, size),
        "texture-synthesis-cli (cargo)": lambda: run_texture_synthesis(ex8, size, workdir),
    }
    for name, runner in peers.items():
        report(progress, 0, 1, f"peer job: {name}")
        got = runner()
        if isinstance(got, str):
            rows.append([name, "peer unavailable", "", got, "", ""])
            continue
        tile8, seconds = got
        smap, exact = recover_source_map(ex8, tile8)
        tile_lin = linear(tile8)
        m = score_vectors(ex_lin, smap, False, tile=tile_lin)
        tiles[name.split()[0]] = tile_lin
        rows.append(
            [
                name,
                f"RGB 1 condition ({exact:.1%} copied pixels)",
                round(seconds, 3),
                *(round(m[k], 5) for k in METRICS),
            ]
        )
        checks[f"speed: our hybrid faster than {name}"] = ours["hybrid"] < seconds
    sheet = workdir / "peer_rgb.png"
    contact_sheet(list(tiles.values()), list(tiles), sheet, columns=len(tiles), cell_inches=3.0)
    return rows, checks, [str(sheet)]


# --------------------------------------------------------------------------- entry
def sizes(quick: bool) -> Sizes:
    """:data:`QUICK` or :data:`FULL`, with the seeds capped by ``HDT_BENCH_SEEDS`` when set.

    The cap applies to the methods table, Fig. 10(c) and the photographs; a
    run that uses it says so in the tables' titles.
    """
    sz = QUICK if quick else FULL
    cap = os.environ.get(SEEDS_ENV)
    if cap:
        n = max(1, int(cap))
        sz = dataclasses.replace(
            sz,
            seeds=min(sz.seeds, n),
            fig_seeds=min(sz.fig_seeds, n),
            photo_seeds=min(sz.photo_seeds, n),
        )
    return sz


def parts() -> tuple[str, ...]:
    """The parts of the benchmark to run: ``HDT_BENCH_SYNTHESIS`` (comma-separated) or all."""
    chosen = os.environ.get(PARTS_ENV)
    if not chosen:
        return PARTS
    names = tuple(p.strip() for p in chosen.split(",") if p.strip())
    unknown = [p for p in names if p not in PARTS]
    if unknown:
        raise ParameterError(
            PARTS_ENV, f"unknown part {unknown[0]!r}; expected some of {', '.join(PARTS)}"
        )
    return names


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    """The tables of :func:`parts` (see the module docstring)."""
    sz = sizes(quick)
    chosen = parts()
    tables, checks, plots = [], {}, []
    towel = workdir / "towel.hdt"
    store_of = lambda path, image, name: analysed(image_store(path, image, name))  # noqa: E731
    crop, tile = (48, 96) if quick else (PHOTO_CROP, PHOTO_TILE)
    if "photos" in chosen:
        t, c, p = photos_table(
            sz.photo_seeds, workdir, store_of, SynthesisParams().method, progress, crop, tile
        )
        tables, plots = [*tables, *t], plots + p
        checks.update(c)
    if "methods" in chosen:
        t, c, p, towel = methods_table(sz, workdir, progress)
        tables, plots = [t, *tables], p + plots
        checks.update(c)
    if "fig10c" in chosen:
        t, c = fig10c_table(sz, workdir, progress)
        tables.append(t)
        checks.update(c)
    if "speed" in chosen:
        if not towel.exists():
            towel = analysed(capture_store(towel, "towel", sz.grid, 128))
        t, c, p = speed_table(sz, towel, workdir, progress)
        tables.append(t)
        checks.update(c)
        plots += p
        t, c = photos_speed_table(workdir, store_of, 1 if quick else 2, progress, crop, tile)
        tables.append(t)
        checks.update(c)
    return BenchResult(stage="synthesize", tables=tables, checks=checks, plots=plots)
