"""Synthesis on real photographs against the peer: tuning and held-out sets (issue #21).

Each photograph is cropped to :data:`CROP` x :data:`CROP` (its top-left corner),
made a single-condition store and analysed with ``hdt analyze`` defaults, as a
new user would; every method synthesizes a :data:`TILE` x :data:`TILE` tile
(default parameters; :data:`EXTRA` adds rows with others) for each seed, and
Resynthesizer (the peer) fills the same tile from the same 8-bit pixels as many
times (it takes no seed: each run moves its fill region instead,
:func:`~.synthesis_peers.peer_shift`), so that both sides are means over as many
tiles.
Every tile is scored on the 8-bit exemplar's values: (a)-(c) of
:mod:`hdt_pipeline.synthesis.metrics`, the perceptual statistic of
:mod:`hdt_pipeline.synthesis.perceptual` and the visible repetition of
:mod:`hdt_pipeline.synthesis.repetition` (the peer through the source map
recovered from its pixels, a polished hybrid on its map before the polish:
:func:`copies_map`). A last table scores (c) and the perceptual statistic of the
default and the peer against the whole photograph too, beside how far the crop
itself and other crops of the photograph are from it (:func:`crop_noise`): at
this crop size the crop is a noisy reference for both.

:data:`TUNING` are the photographs the constants of the new method and
statistics were chosen on (by measuring and by looking); :data:`HELD_OUT` were
never looked at before this benchmark's run and are reported apart.

The visible-repetition threshold was calibrated by looking at the seed-0 tiles
of the tuning set: :data:`VERDICTS` records, per (photograph, synthesizer),
whether the tile looked repetitive; the contact sheet of every photograph
(exemplar, each method, peer) labels each tile with its score and that verdict,
and a check counts the verdicts the threshold agrees with. The default's tile changes
with each change to the method, so its verdicts (:data:`JUDGED_TILES`) name the tile
they judged by its fingerprint (:func:`tile_fingerprint`) and count only while the run
draws that tile.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import time
from pathlib import Path

import numba
import numpy as np

from hdt_pipeline.colour_names import SRGB_REC709
from hdt_pipeline.contact_sheet import contact_sheet
from hdt_pipeline.images import read_image
from hdt_pipeline.progress import ProgressFn, report
from hdt_pipeline.synthesis import SynthesisParams
from hdt_pipeline.synthesis.features import load_features, normalise
from hdt_pipeline.synthesis.metrics import score_vectors, structure_distance
from hdt_pipeline.synthesis.perceptual import perceptual_distance
from hdt_pipeline.synthesis.registry import PATCHES, SYNTHESIS_METHODS
from hdt_pipeline.synthesis.remedy import lattice_strength
from hdt_pipeline.synthesis.repetition import VISIBLE, distinctive_blocks, visible_repetition
from hdt_pipeline.synthesis.synthesize import run_method
from hdt_pipeline.tiles import gather

from . import Table, best_time
from .synthesis_peers import recover_source_map, run_resynthesizer

_ROOT = Path(__file__).resolve().parent
_SKIMAGE_TESTS = _ROOT.parent / "tests" / "data" / "textures" / "skimage"
_PS = _ROOT / "data" / "portilla_simoncelli"
_SKIMAGE = _ROOT / "data" / "skimage"
#: name -> file of the tuning photographs (sources and licences beside each file).
TUNING = {
    "brick": _SKIMAGE_TESTS / "brick.png",
    "grass": _SKIMAGE_TESTS / "grass.png",
    "metal": _PS / "metal.pgm",
    "nuts": _PS / "nuts.pgm",
    "reptil_skin": _PS / "reptil_skin.pgm",
    "text": _PS / "text.pgm",
}
#: name -> file of the held-out photographs: never used to choose anything.
HELD_OUT = {
    "gravel": _SKIMAGE_TESTS / "gravel.png",
    "hubble_deep_field": _SKIMAGE / "hubble_deep_field.png",
    "ihc": _SKIMAGE / "ihc.png",
}
#: Environment variable naming the photographs to run (comma-separated; default all), so
#: that a long run can be split over processes.
PHOTOS_ENV = "HDT_BENCH_PHOTOS"
CROP = 128
TILE = 512
PEER = "Resynthesizer 1.2"
#: The statistics of the table, all 0 = perfect.
STATISTICS = ("patch_coherence", "seam_error", "structure", "perceptual", "repetition")
#: The statistics that are also measured with the whole photograph as the reference
#: (:func:`against_photograph`).
PHOTO_STATISTICS = ("structure_photo", "perceptual_photo")
#: At most this many non-overlapping crops of a photograph measure how far a crop's
#: statistics stray from the whole photograph's (:func:`crop_noise`): each costs a perceptual
#: statistic against the photograph, about 2 s on a 512 x 512 one.
NOISE_CROPS = 4
#: The issue's time goal for one tile, in process (#21), and the seeds it is timed at.
SPEED_GOAL_S = 2.0
SPEED_SEEDS = (0, 1)
#: The statistics the default must be no worse than the peer on; visible repetition is judged
#: against its threshold instead (the issue's goal: no worse on (a)-(c) and the perceptual
#: statistic, and not visibly repetitive).
AGAINST_PEER = STATISTICS[:4]
#: Extra rows: label -> parameters, beside each method's defaults (whose patch methods choose
#: their reuse cost per exemplar, :mod:`hdt_pipeline.synthesis.remedy`): hybrid with the
#: plain placement (the default before that rule, which the verdicts below judged) and with the
#: fixed remedy of the second pass.
PLAIN = {m: f"{m} --reuse 0 (plain)" for m in ("quilt", "hybrid")}
EXTRA = {
    **{label: {"method": m, "reuse": 0.0} for m, label in PLAIN.items()},
    "hybrid --reuse 0.3 --jitter": {"method": "hybrid", "reuse": 0.3, "jitter": True},
}
#: (photograph, synthesizer) -> visibly repetitive, judged by looking at the seed-0 tiles
#: of the tuning set (their contact sheets, photo_NAME.png); quilt and hybrid were judged
#: with the plain placement, their rows :data:`PLAIN`.
#: Only tiles looked at in full are listed; the texture-optimization tiles changed after
#: the calibration (they are judged in BENCHMARKS.md from this run's sheets instead).
VERDICTS: dict[tuple[str, str], bool] = {
    ("grass", "pixel"): False,  # a faint diagonal grain, no copy stands out
    ("grass", PLAIN["quilt"]): True,  # the bright leaves repeat in rows on a lattice
    ("grass", PLAIN["hybrid"]): True,
    # re-judged in the eighth #21 pass, at full size beside the plain hybrid, once the
    # peer's source map was read back right (the first look came with its score of 0.04)
    ("grass", PEER): True,  # rows of the same blade fans along the diagonal, as the plain hybrid's
    ("brick", "pixel"): True,  # one column of small bricks repeated side by side
    (
        "brick",
        PLAIN["quilt"],
    ): False,  # a wall: copies of bricks read as its own period
    ("brick", PLAIN["hybrid"]): False,
    ("brick", PEER): False,
    ("metal", "pixel"): False,
    ("metal", PLAIN["quilt"]): True,  # the same bright ridges recur every few hundred texels
    ("metal", PLAIN["hybrid"]): True,
    ("metal", PEER): True,  # re-judged as grass's: its ridges recur as the plain hybrid's do
    ("nuts", "pixel"): False,
    ("nuts", PLAIN["quilt"]): True,  # the same group of three nuts recurs
    ("reptil_skin", PLAIN["quilt"]): False,  # regular scales hide the copies
    ("reptil_skin", PEER): False,
    ("text", "pixel"): False,
    ("text", PLAIN["quilt"]): True,  # "a function a function a function"
}
#: (photograph, synthesizer) -> (fingerprint of the seed-0 tile judged, visibly repetitive),
#: for the default's tiles, which change with the method: judged at full size (512 x 512) in
#: the eleventh #21 pass. A verdict counts only while the run draws the tile it judged.
JUDGED_TILES: dict[tuple[str, str], tuple[str, bool]] = {
    ("brick", "hybrid"): ("7d79d771b2afd184", False),  # a wall; no brick pattern recurs
    ("grass", "hybrid"): ("7c337716ea308386", False),  # a diagonal grain, as the exemplar's;
    # none of the plain hybrid's rows of blade fans
    ("metal", "hybrid"): ("ce039625e234deaa", False),
    ("nuts", "hybrid"): ("1ab40c2c15fc715a", False),  # no group of nuts shown twice
    ("reptil_skin", "hybrid"): ("9645df327ec76eb6", False),
    # its phrases recur ("seek a single"), as from seven lines of text they must, but never
    # side by side or on a period, as the plain quilt's "a function a function"
    ("text", "hybrid"): ("fb6b7bcf3e622dc2", False),
}


def tile_fingerprint(smap: np.ndarray) -> str:
    """16 hex digits of the SHA-256 of a source map (Ho, Wo, 2), as int32: names one tile."""
    return hashlib.sha256(np.ascontiguousarray(smap, np.int32).tobytes()).hexdigest()[:16]


def verdict(name: str, who: str, tile: str | None) -> bool | None:
    """Whether ``who``'s seed-0 tile of photograph ``name`` (fingerprint ``tile``) was judged
    visibly repetitive by eye; None when it was not judged (or an earlier tile was)."""
    if (name, who) in VERDICTS:
        return VERDICTS[(name, who)]
    judged_tile, judged = JUDGED_TILES.get((name, who), (None, None))
    return judged if judged_tile == tile else None


def photo_8bit(path: Path, crop: int | None = CROP) -> np.ndarray:
    """The top-left ``crop x crop`` of a photograph as (crop, crop, 3) uint8 (grey repeated);
    ``crop`` None: the whole photograph, (H, W, 3)."""
    img = read_image(path)[:crop, :crop]
    if img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    return np.clip(np.round(img[..., :3] * 255.0), 0, 255).astype(np.uint8)


def tile_statistics(
    exemplar: np.ndarray,
    distinct: np.ndarray,
    smap: np.ndarray,
    tile: np.ndarray,
    copies: np.ndarray | None = None,
    photo: np.ndarray | None = None,
) -> dict:
    """(a)-(c), perceptual and visible repetition of one tile of ``exemplar`` (H, W, C) float32.

    ``distinct`` are the exemplar's distinctive blocks (:func:`distinctive_blocks`);
    ``copies``, where given, the map whose verbatim copies the repetition is judged on
    (:func:`copies_map`), else ``smap``; ``photo``, where given, the whole photograph the
    exemplar was cropped from (H2, W2, C) float: (c) and perceptual are measured against
    it too (:data:`PHOTO_STATISTICS`, :func:`against_photograph`).
    """
    m = score_vectors(exemplar, smap, False, tile=tile)
    rep = visible_repetition(smap if copies is None else copies, distinct)
    return {
        **{k: m[k] for k in STATISTICS[:3]},
        "perceptual": perceptual_distance(exemplar, tile),
        "repetition": rep.score,
        "visible": rep.visible,
        **({} if photo is None else against_photograph(exemplar, photo, tile)),
    }


def against_photograph(exemplar: np.ndarray, photo: np.ndarray, tile: np.ndarray) -> dict:
    """(c) and the perceptual statistic of ``tile`` with the whole photograph as the reference.

    A 128 x 128 crop estimates its texture's autocorrelation at lags up to 64 from few
    texel pairs, and its coarsest Gabor responses only inside a 20-texel border; the whole
    photograph (``photo``, (H2, W2, C) float, the crop's source) estimates both from more.
    (c) keeps the crop's lags and weights (``reference``: :func:`structure_distance`);
    the perceptual statistic takes the photograph as its exemplar. ``exemplar`` (H, W, C)
    and ``tile`` (Ho, Wo, C) float.
    """
    return {
        "structure_photo": structure_distance(exemplar, tile, False, reference=photo),
        "perceptual_photo": perceptual_distance(photo, tile),
    }


def crop_noise(photo: np.ndarray, crop: int) -> dict:
    """How far a crop's own statistics are from its photograph's: the reference's noise.

    Each of at most :data:`NOISE_CROPS` non-overlapping ``crop x crop`` crops of ``photo``
    (H2, W2, C) float (evenly spread, the top-left one first) is scored as a tile of
    itself against the photograph (:func:`against_photograph`): (c) between its
    autocorrelation and the photograph's, the perceptual statistic between its responses
    and the photograph's. A tile of a crop can only be judged on (c) and perceptual to
    within about these values.

    Returns
    -------
    dict: ``PHOTO_STATISTICS`` keys, the mean over the crops; ``first_*``, the top-left
    crop's (the benchmark's exemplar); ``crops``, how many were scored.
    """
    ny, nx = photo.shape[0] // crop, photo.shape[1] // crop
    cells = [(y, x) for y in range(ny) for x in range(nx)]
    pick = np.unique(np.linspace(0, len(cells) - 1, min(NOISE_CROPS, len(cells))).round())
    scored = []
    for i in pick.astype(int):
        y, x = cells[i]
        c = photo[y * crop : (y + 1) * crop, x * crop : (x + 1) * crop]
        scored.append(against_photograph(c, photo, c))
    out = {k: float(np.mean([r[k] for r in scored])) for k in PHOTO_STATISTICS}
    out.update({f"first_{k}": scored[0][k] for k in PHOTO_STATISTICS})
    out["crops"] = len(scored)
    return out


def copies_map(features: np.ndarray, smap: np.ndarray, as_run: SynthesisParams) -> np.ndarray:
    """The map visible repetition is judged on: the tile's own, but for a polished hybrid
    its map before the polish (``run_method`` of raw ``features`` with ``polish=0`` and the
    rest as run). The polish breaks copies up along their borders, which hides them from the
    copy test, and leaves their interiors as they are, which is what an eye sees repeated."""
    if as_run.method != "hybrid" or as_run.polish == 0:
        return smap
    return run_method(features, dataclasses.replace(as_run, polish=0))[0]


def _mean(rows: list[dict]) -> dict:
    keys = (*STATISTICS, *(k for k in PHOTO_STATISTICS if k in rows[0]), "time_s")
    out = {k: float(np.mean([r[k] for r in rows])) for k in keys}
    out["visible"] = sum(r["visible"] for r in rows)
    return out


def remedy_label(feats: np.ndarray, chosen: list[float]) -> str:
    """What the automatic remedy chose for the default tiles: the lattice strength of the
    raw analysis features ``feats`` and the reuse cost each seed ran with (``chosen``)."""
    f = normalise(feats, SynthesisParams().max_features)
    return f"lattice {lattice_strength(f):.2f}, reuse {'/'.join(f'{c:g}' for c in chosen)}"


def run_photo(
    name: str,
    path: Path,
    seeds: int,
    workdir: Path,
    store_of,
    progress: ProgressFn | None,
    crop: int = CROP,
    tile: int = TILE,
) -> tuple[dict[str, dict], Path, dict]:
    """Every method and the peer over ``seeds`` runs on one photograph; writes its contact sheet.

    ``store_of(path, image, name)`` makes the analysed single-condition store.

    Returns
    -------
    results : synthesizer -> mean statistics, time and the count of visibly repetitive
        tiles; the default's and the peer's rows also hold :data:`PHOTO_STATISTICS`, and
        the default patch method's ``remedy`` (:func:`remedy_label`)
    sheet : the contact sheet (exemplar, each method's seed-0 tile, the peer's)
    noise : :func:`crop_noise` of the photograph
    """
    ex8 = photo_8bit(path, crop)
    exemplar = ex8.astype(np.float32) / 255.0
    photo = photo_8bit(path, None).astype(np.float32) / 255.0
    store = store_of(workdir / f"photo_{name}.hdt", exemplar, name)
    feats, _ = load_features(store, exemplar.shape[:2])
    distinct = distinctive_blocks(exemplar)
    results, shown, reuse = {}, {"exemplar": exemplar}, {}
    default = SynthesisParams().method
    configs = {**{m: {"method": m} for m in SYNTHESIS_METHODS.names}, **EXTRA}
    for method, extra in configs.items():
        report(progress, 0, 1, f"photographs: {name} {method}")
        rows, reuse[method] = [], []
        for seed in range(seeds):
            p = SynthesisParams(width=tile, height=tile, seed=seed, **extra)
            t0 = time.perf_counter()
            smap, as_run = run_method(feats, p)
            dt = time.perf_counter() - t0
            reuse[method].append(as_run.reuse)
            image = gather(exemplar, smap)
            copies = copies_map(feats, smap, as_run)
            # against the photograph too for the default only: the table shows no other
            stats = tile_statistics(
                exemplar, distinct, smap, image, copies, photo if method == default else None
            )
            rows.append({**stats, "time_s": dt})
            if seed == 0:
                rows[0]["tile"] = tile_fingerprint(smap)
                shown[method] = (image, rows[0])
        results[method] = {**_mean(rows), "tile": rows[0]["tile"]}
    if SYNTHESIS_METHODS.spec(default).can(PATCHES):
        results[default]["remedy"] = remedy_label(feats, reuse[default])
    peer_rows = []
    for run in range(seeds):
        report(progress, run, seeds, f"photographs: {name} peer")
        got = run_resynthesizer(ex8, tile, run)
        if isinstance(got, str):
            break
        tile8, seconds = got
        smap, _ = recover_source_map(ex8, tile8)
        image = tile8.astype(np.float32) / 255.0
        peer_rows.append(
            {**tile_statistics(exemplar, distinct, smap, image, photo=photo), "time_s": seconds}
        )
        if run == 0:
            shown[PEER] = (image, peer_rows[0])
    if peer_rows:
        results[PEER] = _mean(peer_rows)
    sheet = write_sheet(name, shown, workdir / f"photo_{name}.png", crop)
    return results, sheet, crop_noise(photo, crop)


def speed_table(
    workdir: Path,
    store_of,
    repeats: int,
    progress: ProgressFn | None,
    crop: int = CROP,
    tile: int = TILE,
) -> tuple[Table, dict[str, bool]]:
    """The default method's time on every photograph, in process, as the 2 s goal states it.

    Each photograph's analysed store (``store_of``, as in :func:`run_photo`), a warm-up
    run (the cached kernels loaded), then seeds 0 and 1, best of ``repeats`` each, on
    the threads numba has (the goal's machine: 2). One check: the slowest photograph's
    slower seed within :data:`SPEED_GOAL_S`.
    """
    rows, slowest = [], 0.0
    photos = {**TUNING, **HELD_OUT}
    for i, (name, path) in enumerate(photos.items()):
        report(progress, i, len(photos), f"photographs' speed: {name}")
        exemplar = photo_8bit(path, crop).astype(np.float32) / 255.0
        store = workdir / f"photo_{name}.hdt"
        if not store.exists():
            store_of(store, exemplar, name)
        feats, _ = load_features(store, exemplar.shape[:2])
        run_method(feats, SynthesisParams(width=tile, height=tile))
        jobs = [SynthesisParams(width=tile, height=tile, seed=s) for s in SPEED_SEEDS]
        best = [best_time(lambda f=feats, p=p: run_method(f, p), repeats) for p in jobs]
        slowest = max(slowest, *best)
        rows.append([name, *(round(b, 3) for b in best)])
    default = SynthesisParams().method
    table = Table(
        title=f"Speed on the real photographs: the default ({default}), {tile}x{tile} from "
        f"{crop}x{crop}, in process, warm, best of {repeats}, {numba.get_num_threads()} "
        "numba threads",
        columns=["photograph", *(f"seed {s} s" for s in SPEED_SEEDS)],
        rows=rows,
        note="run_method on the analysed single-condition store of each crop, after one "
        "warm-up run; wall seconds.",
    )
    goal = f"speed: the default on every photograph, {tile}x{tile} from {crop}x{crop}"
    return table, {f"{goal} in <= {SPEED_GOAL_S} s": slowest <= SPEED_GOAL_S}


def write_sheet(name: str, shown: dict, path: Path, crop: int) -> Path:
    """Exemplar then each synthesizer's tile, labelled with its repetition and the verdict."""
    images, labels = [shown.pop("exemplar")], [f"{name}: exemplar {crop}x{crop}"]
    for who, (tile, row) in shown.items():
        judged = verdict(name, who, row.get("tile"))
        eye = "" if judged is None else f", by eye: {'repetitive' if judged else 'not repetitive'}"
        if judged is None and (name, who) in JUDGED_TILES:
            eye = ", by eye: an earlier tile"
        images.append(tile)
        labels.append(f"{who}: repetition {row['repetition']:.3f}{eye}")
    return contact_sheet(images, labels, path, colorspace=SRGB_REC709, columns=3, cell_inches=5.2)


def _cell(v: float) -> str:
    return f"{v:.4g}"


def photos_table(
    seeds: int,
    workdir: Path,
    store_of,
    default: str,
    progress: ProgressFn | None,
    crop: int = CROP,
    tile: int = TILE,
) -> tuple[list[Table], dict[str, bool], list[str]]:
    """The tuning and held-out tables, their checks and the contact sheets."""
    tables, checks, plots = [], {}, []
    against_photo: list[list] = []
    agree = total = 0
    only = os.environ.get(PHOTOS_ENV)
    keep = set(only.split(",")) if only else None
    for label, photos in (("tuning", TUNING), ("held-out", HELD_OUT)):
        photos = {k: v for k, v in photos.items() if keep is None or k in keep}
        if not photos:
            continue
        rows = []
        for name, path in photos.items():
            res, sheet, noise = run_photo(
                name, path, seeds, workdir, store_of, progress, crop, tile
            )
            plots.append(str(sheet))
            against_photo += photograph_rows(f"{name} ({label})", res, noise, default)
            for who, r in res.items():
                rows.append(
                    [
                        name,
                        f"{who} ({r['remedy']})" if "remedy" in r else who,
                        *(_cell(r[k]) for k in STATISTICS),
                        f"{r['visible']}/{seeds}",
                        round(r["time_s"], 3),
                    ]
                )
            if PEER in res:
                worse = [k for k in AGAINST_PEER if res[default][k] > res[PEER][k]]
                against = "every statistic of (a)-(c) and perceptual"
                against += "; worse on " * bool(worse)
                checks[
                    f"{label} {name}: the default ({default}) no worse than {PEER} on "
                    + against
                    + ", ".join(worse)
                ] = not worse
            checks[f"{label} {name}: the default ({default}) not visibly repetitive (any seed)"] = (
                res[default]["visible"] == 0
            )
            for who, r in res.items():
                judged = verdict(name, who, r.get("tile"))
                if judged is not None:
                    total += 1
                    agree += (r["repetition"] > VISIBLE) == judged
        tables.append(
            Table(
                title=f"Real photographs, {label} set: {tile}x{tile} tiles from {crop}x{crop} "
                f"crops, mean over {seeds} seed{'s' if seeds > 1 else ''}; peer in the same run",
                columns=[
                    "photograph",
                    "synthesizer",
                    "(a) patch coherence",
                    "(b) seam error",
                    "(c) structure",
                    "perceptual",
                    "visible repetition",
                    "visibly repetitive tiles",
                    "seconds",
                ],
                rows=rows,
                note=_NOTE,
            )
        )
    if against_photo:
        tables.append(
            Table(
                title=f"Real photographs: (c) and perceptual with the whole photograph as the "
                f"reference, and the crop's own noise ({crop}x{crop} crops, {tile}x{tile} tiles, "
                f"mean over {seeds} seed{'s' if seeds > 1 else ''})",
                columns=[
                    "photograph",
                    "statistic",
                    "the crop vs the photograph",
                    "other crops vs the photograph (mean)",
                    f"default ({default}) vs the crop",
                    f"{PEER} vs the crop",
                    f"default ({default}) vs the photograph",
                    f"{PEER} vs the photograph",
                ],
                rows=against_photo,
                note=_PHOTO_NOTE,
            )
        )
    if total:
        checks[
            f"visible repetition: threshold {VISIBLE} agrees with {agree} of {total} tiles judged "
            "by eye"
        ] = agree == total
    return tables, checks, plots


def photograph_rows(name: str, res: dict, noise: dict, default: str) -> list[list]:
    """The two rows ((c), perceptual) of the against-the-photograph table for one photograph:
    ``res`` of :func:`run_photo`, ``noise`` of :func:`crop_noise`."""
    rows = []
    for stat, label in (("structure", "(c) structure"), ("perceptual", "perceptual")):
        key = f"{stat}_photo"
        peer = res.get(PEER)
        rows.append(
            [
                name,
                label,
                _cell(noise[f"first_{key}"]),
                f"{_cell(noise[key])} ({noise['crops']} crops)",
                _cell(res[default][stat]),
                _cell(peer[stat]) if peer else "-",
                _cell(res[default][key]),
                _cell(peer[key]) if peer else "-",
            ]
        )
    return rows


_PHOTO_NOTE = (
    "Every synthesizer sees only the top-left crop; the whole photograph is a larger sample "
    "of the same texture (where it is stationary). (c) keeps the crop's lags (up to half "
    "its side) and weights and compares the tile's autocorrelation with the photograph's; "
    "perceptual takes the photograph as the exemplar. 'The crop vs the photograph' scores "
    "the crop itself as a tile: a copy of the crop is that far from its texture, and "
    "differences between tiles well below it are within the crop's own noise. Where the "
    "crops themselves stray far (a photograph that is not stationary at this scale), the "
    "photograph is no better a reference than the crop. Informative only: the goal's checks "
    "use the crop."
)

_NOTE = (
    "Single-condition stores of the top-left crop of each photograph (grey ones "
    "repeated into RGB), `hdt analyze` and `hdt synthesize` defaults; the peer fills the same "
    "tile from the same 8-bit pixels, once per seed with its fill region moved (it takes no "
    "seed; its seconds include its larger canvas, see the speed table). All statistics are "
    "0 = perfect and computed on the 8-bit exemplar's values: "
    "perceptual = sliced Wasserstein distance of multi-scale Gabor response distributions; "
    f"visible repetition = fraction of the tile in copies repeated nearby or at one period "
    f"(a tile above {VISIBLE} is visibly repetitive, threshold calibrated by eye on the tuning "
    "set). Contact sheets: photo_NAME.png (seed 0, labelled with the repetition score and, "
    "on the tuning set, the verdict by eye)."
)
