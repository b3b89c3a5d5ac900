"""The Bonn formats: read throughput, ingest memory, rate against error, a UBO2014-sized file.

1. **Read throughput** of each format against the plain decode of the same bytes,
   in the same run, one thread: a UBO2003 zip (JPEG) and an ATRIUM zip (HDR) of
   81 images at UBO2003's 256 x 256 px read
   member by member in place (:class:`~hdt_pipeline.formats.bonn_zip.BonnZip`)
   against OpenImageIO reading the same member bytes as files (page-cached); a
   ``.btf`` read condition by condition (:class:`~hdt_pipeline.formats.ubo2014_reader.
   BtfReader`) against numpy decoding the same half planes and multiplying them.
   Times are the process's CPU seconds (every thread), ours and plain alternating,
   the best of :data:`REPEATS`: on a shared machine the wall time of a loop is mostly
   the time it waited for a core. Target: ratio (plain time / ours) >= 0.7.
2. **Ingest memory**: ``hdt ingest`` of a zip and of a ``.btf`` with few and with many
   conditions, in subprocesses (peak RSS, :func:`benchmarks.memory.measure`); flat
   means the larger peak is within 25 % (and 32 MB) of the smaller.
3. **Rate against error** on the towel and the leather (paper127 at 128 px:
   16,129 x 128 x 128 each):
   one randomized SVD sketch (rank 64 + 10, one power iteration as `hdt export`: four
   passes) gives every K's factorization
   (the truncation is an orthogonal projection, so its error is exact from the
   singular values); each K is written as a half ``.btf`` and its bytes give the
   ratio against the float16 store; the file's own error is also measured by
   decoding every condition for some K. Beside it: colour model 11 (its own
   sketch, every K's file decoded); the FMF1 layout (one factorization of the
   (conditions x channels) x texels matrix, its own sketch, exact errors from its
   singular values and some K's files decoded); the analysis's subsampling at the
   same bytes (m = file bytes / bytes of one condition, the others interpolated,
   :func:`~hdt_pipeline.analysis.reconstruction.reconstruction_error`), both the
   greedy ranking's top m and the set ``hdt analyze --keep m --method greedy``
   keeps (refined by exchanges; one ranking for every m, checked against one real
   ``analyze`` run); and the float16 store itself (its error against the float32
   renders, on a sample of conditions). Goal: ratio >= 200:1 at relative RMSE <= 3 %.
   Beside the sketch's errors, the floor: the exact singular values
   (:mod:`benchmarks.rank_floor`, ARPACK) give by Eckart-Young the least error any
   rank-K factorization of each matrix has (DFMF per channel, FMF1; so any file of
   those layouts in linear values); at the largest K (and per-channel split) whose
   written file keeps ratio >= 200:1, it says whether any such file can meet the goal.
4. **A UBO2014-sized file**: 22,801 conditions (ubo151) x 400 x 400, K = 32, half,
   written from random factors directly (:func:`~hdt_pipeline.formats.
   ubo2014_writer.write_factors`, 35 MB): one condition read (target <= 50 ms, the
   median wall time of 21 after a warm-up; the median CPU time beside it), and
   ``hdt ingest --size 128`` of the whole file with its peak RSS.

``--quick`` shrinks every part (grids ``coarse``/``medium``, 32-100 px).
"""

from __future__ import annotations

import bisect
import os
import shutil
import time
import zipfile
from pathlib import Path

import numpy as np

from hdt_pipeline import grids, images
from hdt_pipeline.capture import capture_store
from hdt_pipeline.capture.render import render_conditions
from hdt_pipeline.colour_names import LINEAR_REC709, SRGB_REC709
from hdt_pipeline.export.params import POWER_ITERATIONS
from hdt_pipeline.formats import factorize
from hdt_pipeline.formats.bonn_zip import BonnZip, member_name
from hdt_pipeline.formats.color_models import encode_logluv
from hdt_pipeline.formats.ubo2014_reader import BtfReader
from hdt_pipeline.formats.ubo2014_writer import (
    fmf_rows,
    product_layout,
    truncated_factors,
    truncated_fmf_factors,
    write_factors,
    write_fmf_factors,
)
from hdt_pipeline.progress import ProgressFn, report
from hdt_pipeline.store import open_store, read_conditions

from . import BenchResult, Table, rank_floor
from .memory import measure, peak_rss_self

MB = 1024 * 1024
#: read throughput: plain time / ours must be at least this
RATIO_TARGET = 0.7
#: ingest peak: the larger run within this factor (and FLAT_SLACK) of the smaller
FLAT_FACTOR = 1.25
FLAT_SLACK = 32 * MB
#: the delivery goal of issue 17
GOAL_RATIO = 200.0
GOAL_ERROR = 0.03
#: one-condition read of the UBO2014-sized file, seconds
ONE_CONDITION_TARGET = 0.050
KS = (4, 8, 16, 24, 32, 48, 64)
#: the procedural materials of the rate/error table
RATE_MATERIALS = ("towel", "leather")
OVERSAMPLE = 10

#: quick / full sizes
SIZES = {
    True: {
        "read_grid": "coarse-light",
        "read_px": 128,
        "zip_grid": "coarse",
        "zip_px": 32,
        "zip_small": "coarse-light",
        "btf_grid": "medium",
        "btf_px": 64,
        "btf_small": "coarse",
        "rate_grid": "medium",
        "rate_px": 32,
        "measured_ks": KS,
        "ubo_grid": "medium",
        "ubo_px": 100,
        "ubo_size": 32,
    },
    False: {
        "read_grid": "ubo81-light",
        "read_px": 256,
        "zip_grid": "ubo81",
        "zip_px": 64,
        "zip_small": "ubo81-light",
        "btf_grid": "paper127",
        "btf_px": 128,
        "btf_small": "coarse",
        "rate_grid": "paper127",
        "rate_px": 128,
        "measured_ks": (8, 32),
        "ubo_grid": "ubo151",
        "ubo_px": 400,
        "ubo_size": 128,
    },
}


#: repeats of each timed read loop (ours and the plain one alternate; the best counts)
REPEATS = 5


def _best_pair(ours, plain, repeats: int = REPEATS) -> tuple[float, float]:
    """Best CPU seconds of ``ours()`` and of ``plain()``, run alternately (the machine is
    shared: CPU time leaves out the waits for a core, and alternating keeps a busy spell
    from landing on one side only)."""
    best = [float("inf"), float("inf")]
    for _ in range(repeats):
        for i, fn in enumerate((ours, plain)):
            t0 = time.process_time()
            fn()
            best[i] = min(best[i], time.process_time() - t0)
    return best[0], best[1]


def _load() -> str:
    """The 1-minute load average, for the notes."""
    return f"{os.getloadavg()[0]:.1f}"


# --------------------------------------------------------------------------- test files
def write_archive(path: Path, grid_name: str, size: int, ext: str, folder: Path | None = None):
    """A Bonn archive of the towel on a grid; with ``folder``, the same bytes as files too."""
    g = grids.grid(grid_name)
    tmp = path.parent / f"enc{ext}"
    tmp.mkdir(exist_ok=True)
    if folder is not None:
        folder.mkdir(exist_ok=True)
    space, depth = (SRGB_REC709, "uint8") if ext == ".jpg" else (LINEAR_REC709, "float")
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as zf:
        for start in range(0, g.n, 256):
            cond = g.conditions[start : start + 256]
            px = np.clip(render_conditions("towel", cond, size), 0.0, 1.0)
            for c, p in zip(np.degrees(cond), px, strict=True):
                name = member_name(*c, ext)
                images.write_image(tmp / f"x{ext}", p, space, depth)
                blob = (tmp / f"x{ext}").read_bytes()
                zf.writestr(name, blob)
                if folder is not None:
                    (folder / name).write_bytes(blob)
    shutil.rmtree(tmp)
    return g


def write_synthetic_btf(path: Path, grid_name: str, size: int, k: int, seed: int = 0) -> int:
    """A DFMF file of random rank-``k`` factors (half) on a named grid; returns its bytes.

    Positive-leaning values near 0.3 (a first component that dominates), as measured data.
    """
    g = grids.grid(grid_name)
    views, lights, _ = product_layout(g.conditions)
    n, p = g.n, size * size
    rng = np.random.default_rng(seed)
    factors = []
    for _ in range(3):
        u = rng.standard_normal((n, k)) * 0.3
        u[:, 0] = 1.0 + 0.2 * rng.random(n)
        sxv = rng.standard_normal((p, k)) * 0.02
        sxv[:, 0] = 0.3 + 0.1 * rng.random(p)
        factors.append((np.linalg.norm(sxv, axis=0), u, sxv))
    return write_factors(
        path,
        factors,
        views=views,
        lights=lights,
        height=size,
        width=size,
        channel_names=("R", "G", "B"),
        scalar="half",
    )


# --------------------------------------------------------------------------- 1. throughput
def _zip_throughput(workdir: Path, grid_name: str, size: int, ext: str) -> list:
    archive, folder = workdir / f"read{ext}.zip", workdir / f"read{ext}"
    g = write_archive(archive, grid_name, size, ext, folder)
    files = sorted(folder.iterdir())
    with BonnZip(archive) as z:
        t_ours, t_plain = _best_pair(
            lambda: [z.read(i) for i in range(z.listing.n)],
            lambda: [images.read_image(f) for f in files],
        )
    shutil.rmtree(folder)
    fmt = "UBO2003 zip (JPEG)" if ext == ".jpg" else "ATRIUM zip (HDR)"
    return [
        fmt,
        g.n,
        f"{size} px",
        t_ours,
        t_plain,
        t_plain / t_ours,
        "OIIO reading the same member bytes as files",
    ]


def _btf_throughput(workdir: Path, grid_name: str, size: int) -> list:
    path = workdir / "read.btf"
    write_synthetic_btf(path, grid_name, size, 32)
    rows = np.random.default_rng(1).integers(0, grids.grid(grid_name).n, 64)
    with BtfReader(path) as btf:
        btf.read_condition(0)  # compile / load the kernels
        raw = path.read_bytes()  # the same bytes, in memory
        planes = btf.header.planes

        def plain() -> None:
            for r in rows:
                for pl in planes:
                    u = np.frombuffer(
                        raw, "<f2", pl.components, pl.u_offset + 2 * r * pl.components
                    )
                    sxv = np.frombuffer(raw, "<f2", pl.cols * pl.components, pl.sxv_offset)
                    sxv.reshape(pl.cols, pl.components).astype(np.float32) @ u.astype(np.float32)

        t_ours, t_plain = _best_pair(lambda: [btf.read_condition(int(r)) for r in rows], plain)
    path.unlink()
    return [
        "UBO2014 .btf (DFMF, half, K = 32)",
        len(rows),
        f"{size} px",
        t_ours,
        t_plain,
        t_plain / t_ours,
        "numpy: half planes -> float32, matrix-vector product",
    ]


# --------------------------------------------------------------------------- 2. memory
def _ingest_peaks(workdir: Path, sizes: dict) -> tuple[list, dict]:
    rows, checks = [], {}
    logs = workdir / "logs"
    logs.mkdir(exist_ok=True)
    cases = [
        ("zip (JPEG)", ".zip", sizes["zip_small"], sizes["zip_grid"], sizes["zip_px"]),
        (".btf (K = 16)", ".btf", sizes["btf_small"], sizes["btf_grid"], sizes["btf_px"]),
    ]
    for label, suffix, small, large, px in cases:
        peaks = []
        for grid_name in (small, large):
            src = workdir / f"mem-{grid_name}{suffix}"
            if suffix == ".zip":
                write_archive(src, grid_name, px, ".jpg")
            else:
                write_synthetic_btf(src, grid_name, px, 16)
            store = workdir / "mem.hdt"
            m = measure(["ingest", src, "--out", store], logs / f"{grid_name}{suffix}.log")
            n = grids.grid(grid_name).n
            rows.append(
                [
                    label,
                    grid_name,
                    n,
                    f"{px} px",
                    src.stat().st_size / MB,
                    m.peak_rss / MB,
                    m.seconds,
                ]
            )
            peaks.append(m.peak_rss)
            src.unlink()
            shutil.rmtree(store)
        checks[f"ingest {label}: peak RSS flat in the number of conditions"] = peaks[1] <= max(
            FLAT_FACTOR * peaks[0], peaks[0] + FLAT_SLACK
        )
    return rows, checks


# --------------------------------------------------------------------------- 3. rate / error
def _rate_error(workdir: Path, sizes: dict, material: str) -> tuple[list, dict]:
    """One material's rate/error rows (K = :data:`KS`, then the float16 store) and checks.

    Row: K, file MB, ratio, rgb SVD error, rgb file error (measured K only), logluv
    file error, FMF ratio, FMF SVD error, FMF file error (measured K only), kept m,
    subsampling error of the ranking's top m, of ``hdt analyze --keep m``'s set, the
    exact rank-K floor of rgb (DFMF) and of FMF (:mod:`benchmarks.rank_floor`).
    """
    from hdt_pipeline.analysis.reconstruction import reconstruction_error

    grid_name, px = sizes["rate_grid"], sizes["rate_px"]
    store_path = capture_store(workdir / f"{material}.hdt", material, grid_name, px)
    st = open_store(store_path)
    h, w, c = st.shape
    n, p = st.n, h * w
    one_condition = p * c * 2
    f16_bytes = n * one_condition
    views, lights, file_row = product_layout(st.conditions)
    geometry = {
        "views": views,
        "lights": lights,
        "height": h,
        "width": w,
        "channel_names": ("R", "G", "B"),
    }
    block = max(1, (64 * MB) // (p * c * 4))

    def read(a: int, b: int) -> np.ndarray:
        return read_conditions(st, np.arange(a, b))

    t0 = time.perf_counter()
    q = POWER_ITERATIONS  # as `hdt export` factorizes
    sk = factorize.sketch(read, n, p, c, max(KS) + OVERSAMPLE, power_iterations=q, block=block)
    t_sketch = time.perf_counter() - t0
    # colour model 11: the same sketch on the encoded channels, every K decoded from its file
    sk_log = factorize.sketch(
        lambda a, b: encode_logluv(read(a, b)),
        n,
        p,
        c,
        max(KS) + OVERSAMPLE,
        power_iterations=q,
        block=block,
    )
    # FMF: one factorization of the (conditions x channels) x texels matrix
    sk_fmf = factorize.sketch(
        fmf_rows(read, c), n * c, p, 1, max(KS) + OVERSAMPLE, power_iterations=q, block=block * c
    )
    # the floor: the exact top singular values of every channel and of the FMF matrix
    t0 = time.perf_counter()
    spec = rank_floor.spectrum(read, n, p, c, max(KS), block=block)
    t_floor, rss_floor = time.perf_counter() - t0, peak_rss_self()

    def write_k(sketch, k: int | tuple[int, ...], layout: str) -> tuple[Path, int]:
        """The rank-k file of ``sketch`` (per channel k for dfmf) in the working folder:
        (path, bytes)."""
        ks = k if isinstance(k, tuple) else (k,) * c
        path = workdir / f"{material}-{layout}-k{'-'.join(map(str, ks))}.btf"
        if layout == "fmf":
            size = write_fmf_factors(
                path, truncated_fmf_factors(sketch, k, file_row, c), **geometry
            )
        else:
            size = write_factors(
                path, truncated_factors(sketch, ks, file_row), color_model=layout, **geometry
            )
        return path, size

    def measured(sketch, k, layout: str, decode: bool = True) -> tuple[float | None, int]:
        """The rank-k file's decoded error (if ``decode``) and bytes; the file is removed."""
        path, size = write_k(sketch, k, layout)
        err = _file_error(path, st, file_row) if decode else None
        path.unlink()
        return err, size

    log_err = {k: measured(sk_log, k, "logluv")[0] for k in KS}
    fmf = {k: measured(sk_fmf, k, "fmf", k in sizes["measured_ks"]) for k in KS}
    files = {k: write_k(sk, k, "rgb") for k in KS}
    # the analysis's subsampling at the same bytes: m = the file's bytes / one condition's
    m_of = {k: max(1, min(n - 1, files[k][1] // one_condition)) for k in KS}
    ranking, refined, same_as_analyze = _subsampling_sets(
        store_path, st, sorted(set(m_of.values()))
    )
    rows = []
    for k in KS:
        path, size = files[k]
        m = m_of[k]
        rows.append(
            [
                k,
                size / MB,
                f16_bytes / size,
                _svd_error(sk, k),
                _file_error(path, st, file_row) if k in sizes["measured_ks"] else None,
                log_err[k],
                f16_bytes / fmf[k][1],
                _svd_error(sk_fmf, k),
                fmf[k][0],
                m,
                reconstruction_error(st, ranking[:m])["rel_rmse"],
                reconstruction_error(st, refined[m])["rel_rmse"],
                spec.floor((k,) * c),
                spec.fmf_floor(k),
            ]
        )
        path.unlink()
    at_goal = _floor_at_goal(
        spec,
        lambda k, layout: (
            f16_bytes / measured(sk_fmf if layout == "fmf" else sk, k, layout, False)[1]
        ),
    )
    f16_err = _float16_error(st, material, px)
    checks = {
        f"{material} rate/error goal: ratio >= {GOAL_RATIO:g}:1 at relative RMSE <= "
        f"{GOAL_ERROR:.0%} (any layout or colour model)": _goal_met(rows),
        f"{material}: factorized beats subsampling (analyze --keep m) at the same bytes "
        "for every K": all(_rgb_error(r) < r[11] for r in rows),
        f"{material}: rgb (model 0) beats logluv (model 11) for every K": all(
            _rgb_error(r) < r[5] for r in rows
        ),
        f"{material}: the subsampling sets are hdt analyze --keep m's": same_as_analyze,
        f"{material}: the exact rank-K floor (Eckart-Young) at ratio >= {GOAL_RATIO:g}:1 is <= "
        f"{GOAL_ERROR:.0%} (some linear DFMF or FMF1 file could meet the goal)": min(
            f for _, _, f in at_goal.values()
        )
        <= GOAL_ERROR,
    }
    shutil.rmtree(store_path)
    f16_row = ["float16 zarr (the store)", f16_bytes / MB, 1.0, f16_err, f16_err, f16_err]
    rows.append([*f16_row, 1.0, f16_err, f16_err, n, 0.0, 0.0, None, None])
    info = {
        "checks": checks,
        "sketch_s": t_sketch,
        "n": n,
        "px": px,
        "grid": grid_name,
        "floor_s": t_floor,
        "floor_gb": 8 * c * n * p / 1e9,
        "floor_rss_gb": rss_floor / 1e9,
        "at_goal": at_goal,
    }
    return rows, info


def _floor_at_goal(spec: rank_floor.Spectrum, ratio) -> dict[str, tuple]:
    """The least error a file of ratio >= :data:`GOAL_RATIO` can have, per layout.

    ``ratio(k, layout)``: the written file's ratio, ``k`` an int (every channel;
    ``layout`` "rgb" or "fmf") or a per-channel tuple ("rgb"). Returns per
    "dfmf" (one K), "dfmf split" (per channel K of the largest sum, the split
    :meth:`~benchmarks.rank_floor.Spectrum.best_split`) and "fmf": (K, the file's
    ratio, its floor); K = 0 with ratio None and floor 1 (nothing kept) when no K up
    to the spectrum's size makes the ratio.
    """
    c, top = spec.s.shape

    def largest(ok, hi: int) -> int:
        """The largest k in 1..hi with ``ok(k)`` (true up to some k, false after), or 0."""
        return bisect.bisect_left(range(1, hi + 1), True, key=lambda k: not ok(k))

    k_rgb = largest(lambda k: ratio(k, "rgb") >= GOAL_RATIO, top)
    total = largest(lambda t: ratio(spec.best_split(t), "rgb") >= GOAL_RATIO, c * top)
    k_fmf = largest(lambda k: ratio(k, "fmf") >= GOAL_RATIO, top)
    split = spec.best_split(total)
    found = {
        "dfmf": (k_rgb, "rgb", spec.floor((k_rgb,) * c)),
        "dfmf split": (split, "rgb", spec.floor(split)),
        "fmf": (k_fmf, "fmf", spec.fmf_floor(k_fmf)),
    }
    return {
        name: (k, ratio(k, layout) if np.any(k) else None, floor)
        for name, (k, layout, floor) in found.items()
    }


def _svd_error(sk: factorize.Sketch, k: int) -> float:
    """Relative RMSE of the rank-k truncation over every channel, exact from the singular values."""
    kept = float((sk.s[:, :k] ** 2).sum())
    total = float(sk.norm2.sum())
    return float(np.sqrt(max(total - kept, 0.0) / total))


def _goal_met(rows: list) -> bool:
    """Some file (dfmf rgb, logluv or fmf) of ratio >= :data:`GOAL_RATIO` within the error."""
    errors = [min(_rgb_error(r), r[5]) for r in rows if r[2] >= GOAL_RATIO]
    errors += [_fmf_error(r) for r in rows if r[6] >= GOAL_RATIO]
    return bool(errors and min(errors) <= GOAL_ERROR)


def _subsampling_sets(
    store_path: Path, st, ms: list[int]
) -> tuple[np.ndarray, dict[int, np.ndarray], bool]:
    """The greedy ranking, and for every m the kept set ``hdt analyze --keep m --method greedy``
    gives (the ranking's top m refined by exchanges, the analysis's defaults), from one
    ranking pass; and whether the smallest m's set equals a real ``analyze`` run's."""
    from hdt_pipeline.analysis import AnalysisParams, analyze
    from hdt_pipeline.analysis.analyze import rank_conditions, ranking_factor
    from hdt_pipeline.analysis.interpolation import Neighbourhood
    from hdt_pipeline.analysis.ranking import select
    from hdt_pipeline.analysis.refine import refine, refine_factor
    from hdt_pipeline.store import groups, read_group

    params = AnalysisParams(keep=ms[0], method="greedy")
    factor = ranking_factor(st.shape, params.resolution)
    ranked = rank_conditions(st, "greedy", factor, None, refine_factor(st.shape, factor))
    nb = Neighbourhood.from_grid(st.grid)
    refined = {
        m: refine(select(ranked.ranking, m), ranked.coarse, nb, params.refine).kept for m in ms
    }
    analyze(store_path, params)
    arrays, _ = read_group(store_path, groups.ANALYSIS)
    same = bool(np.array_equal(np.asarray(arrays["kept"], np.int64), refined[ms[0]]))
    return ranked.ranking.order.astype(np.int64), refined, same


def _rgb_error(row: list) -> float:
    """A rate row's colour-model-0 error: the file's decoded one where measured, else the SVD's."""
    return row[4] if row[4] is not None else row[3]


def _fmf_error(row: list) -> float:
    """A rate row's FMF error: the file's decoded one where measured, else the SVD's."""
    return row[8] if row[8] is not None else row[7]


def _file_error(path: Path, st, file_row: np.ndarray) -> float:
    """Relative RMSE of a ``.btf`` file's decoded values against the store, every condition."""
    store_row = np.empty_like(file_row)
    store_row[file_row] = np.arange(file_row.size)
    num = den = 0.0
    with BtfReader(path) as btf:
        for start in range(0, btf.header.n_conditions, 256):
            rows = np.arange(start, min(start + 256, btf.header.n_conditions))
            got = btf.read_conditions(rows).astype(np.float64)
            want = read_conditions(st, store_row[rows]).astype(np.float64)
            num += float(((got - want) ** 2).sum())
            den += float((want**2).sum())
    return float(np.sqrt(num / den))


def _float16_error(st, material: str, px: int) -> float:
    """The float16 store against the float32 renders, on every 16th condition."""
    idx = np.arange(0, st.n, 16)
    truth = render_conditions(material, st.conditions[idx], px).astype(np.float64)
    got = read_conditions(st, idx).astype(np.float64)
    return float(np.sqrt(((got - truth) ** 2).sum() / (truth**2).sum()))


def _plot_rate(panels: list[tuple[str, list]], out: Path, what: str) -> Path:
    """One log-log panel per material: (material, rows of :func:`_rate_error`)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0 * len(panels), 4.4), dpi=100)
    for i, (material, rows) in enumerate(panels):
        _rate_panel(fig.add_subplot(1, len(panels), i + 1), material, rows, what)
    fig.tight_layout()
    fig.savefig(out)
    return out


def _rate_panel(ax, material: str, rows: list, what: str) -> None:
    *rows, (_, _, _, f16_err, *_rest) = rows
    ratio = [r[2] for r in rows]
    ax.plot(ratio, [r[3] for r in rows], "o-", label="factorized .btf, rgb (model 0), SVD error")
    meas = [(r[2], r[4]) for r in rows if r[4] is not None]
    if meas:
        ax.plot(*zip(*meas, strict=True), "kx", ms=9, label="factorized .btf, rgb, file decoded")
    ax.plot(ratio, [r[5] for r in rows], "v-", label="factorized .btf, logluv (model 11), decoded")
    ax.plot(
        [r[6] for r in rows], [r[7] for r in rows], "^-", label="factorized .btf, fmf (one for RGB)"
    )
    ax.plot(ratio, [r[12] for r in rows], "-", color="k", lw=0.8, label="rgb floor (exact SVD)")
    ax.plot([r[6] for r in rows], [r[13] for r in rows], "--", color="k", lw=0.8, label="fmf floor")
    ax.plot(ratio, [r[10] for r in rows], "s:", label="subsampling: ranking's top m, same bytes")
    ax.plot(ratio, [r[11] for r in rows], "s--", label="subsampling: analyze --keep m, same bytes")
    ax.plot([1.0], [f16_err], "D", label="float16 store (vs float32)")
    for r in rows:
        ax.annotate(
            f"K={r[0]}", (r[2], r[3]), textcoords="offset points", xytext=(4, 4), fontsize=7
        )
    ax.axvline(GOAL_RATIO, color="grey", lw=0.8, ls=":")
    ax.axhline(GOAL_ERROR, color="grey", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("compression ratio against the float16 store")
    ax.set_ylabel("relative RMSE over every condition")
    ax.set_title(f"Rate against error: {material}, {what}", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")


# --------------------------------------------------------------------------- 4. UBO2014 size
def _ubo_sized(workdir: Path, sizes: dict) -> tuple[list, dict]:
    grid_name, px = sizes["ubo_grid"], sizes["ubo_px"]
    path = workdir / "ubo-sized.btf"
    t0 = time.perf_counter()
    nbytes = write_synthetic_btf(path, grid_name, px, 32)
    t_write = time.perf_counter() - t0
    t0 = time.perf_counter()
    with BtfReader(path) as btf:
        t_open = time.perf_counter() - t0
        btf.read_condition(0)  # warm-up: kernels and the first pages
        times, cpu = [], []
        for r in np.random.default_rng(2).integers(0, btf.header.n_conditions, 21):
            t0, c0 = time.perf_counter(), time.process_time()
            btf.read_condition(int(r))
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        n = btf.header.n_conditions
    store = workdir / "ubo-sized.hdt"
    logs = workdir / "logs"
    logs.mkdir(exist_ok=True)
    m = measure(["ingest", path, "--out", store, "--size", sizes["ubo_size"]], logs / "ubo.log")
    st = open_store(store)
    store_mb = st.n * int(np.prod(st.shape)) * 2 / MB
    shutil.rmtree(store)
    path.unlink()
    median = float(np.median(times))
    row = [
        f"{grid_name}: {n} x {px} x {px}, K = 32 half",
        nbytes / MB,
        t_write,
        t_open,
        median * 1e3,
        max(times) * 1e3,
        float(np.median(cpu)) * 1e3,
        sizes["ubo_size"],
        m.seconds,
        m.peak_rss / MB,
        store_mb,
    ]
    return [row], {
        f"one condition of {n} x {px} px read in <= 50 ms": median <= ONE_CONDITION_TARGET
    }


# --------------------------------------------------------------------------- run
def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    sizes = SIZES[quick]
    report(progress, 0, 4, "read throughput")
    reads = [
        _zip_throughput(workdir, sizes["read_grid"], sizes["read_px"], ".jpg"),
        _zip_throughput(workdir, sizes["read_grid"], sizes["read_px"], ".hdr"),
        _btf_throughput(workdir, sizes["btf_grid"], sizes["btf_px"]),
    ]
    checks = {f"read {r[0]}: ratio >= {RATIO_TARGET}": r[5] >= RATIO_TARGET for r in reads}
    report(progress, 1, 4, "ingest memory")
    peaks, peak_checks = _ingest_peaks(workdir, sizes)
    checks.update(peak_checks)
    report(progress, 2, 4, "rate / error")
    rates = {m: _rate_error(workdir, sizes, m) for m in RATE_MATERIALS}
    for _rows, info in rates.values():
        checks.update(info["checks"])
    plot = _plot_rate(
        [(m, rows) for m, (rows, _) in rates.items()],
        workdir / "formats_rate.png",
        f"{info['grid']} {info['n']} x {info['px']} px",
    )
    report(progress, 3, 4, "UBO2014-sized file")
    ubo_rows, ubo_checks = _ubo_sized(workdir, sizes)
    checks.update(ubo_checks)
    report(progress, 4, 4, "done")
    tables = [
        Table(
            title="Read throughput against the plain decode of the same bytes (one thread)",
            columns=[
                "format",
                "conditions",
                "size",
                "ours s",
                "plain s",
                "ratio plain/ours",
                "plain decode",
            ],
            rows=reads,
            note=f"CPU seconds of the process, best of {REPEATS}, ours and plain alternating "
            f"(load average {_load()}); ratio >= 1: ours is faster. Zip members are read in "
            "place: a JPEG decoded from its bytes (Pillow), an HDR from a file in RAM (tmpfs) "
            "for OIIO; the plain loop reads the same bytes from page-cached files.",
        ),
        Table(
            title="Ingest peak RSS against the number of conditions (subprocesses)",
            columns=["source", "grid", "conditions", "size", "file MB", "peak RSS MB", "s"],
            rows=peaks,
            note="RSS includes the interpreter and its libraries.",
        ),
        *(_rate_table(material, rows, info) for material, (rows, info) in rates.items()),
        Table(
            title="A UBO2014-sized file (random factors, written directly)",
            columns=[
                "file",
                "file MB",
                "write s",
                "open s",
                "one condition ms (median)",
                "max ms",
                "one condition CPU ms (median)",
                "ingest --size",
                "ingest s",
                "ingest peak RSS MB",
                "store MB",
            ],
            rows=ubo_rows,
            note="one condition: the median of 21 random conditions after one warm-up read "
            f"(wall time; CPU time of the process beside it), load average {_load()}.",
        ),
    ]
    return BenchResult(stage="formats", tables=tables, checks=checks, plots=[str(plot)])


def _rate_table(material: str, rows: list, info: dict) -> Table:
    return Table(
        title=f"Rate against error: {material}, {info['grid']} ({info['n']} conditions) at "
        f"{info['px']} px",
        columns=[
            "K",
            "file MB",
            "ratio vs float16",
            "rel RMSE rgb (SVD)",
            "rel RMSE rgb (file decoded)",
            "rel RMSE logluv (file decoded)",
            "fmf ratio vs float16",
            "rel RMSE fmf (SVD)",
            "rel RMSE fmf (file decoded)",
            "subsampling: kept",
            "subsampling rel RMSE (ranking's top m)",
            "subsampling rel RMSE (analyze --keep m)",
            "rel RMSE rgb floor (exact SVD, Eckart-Young)",
            "rel RMSE fmf floor (exact SVD, Eckart-Young)",
        ],
        rows=rows,
        note=f"one sketch of rank {max(KS)} + {OVERSAMPLE} ({info['sketch_s']:.1f} s, "
        f"{2 + 2 * POWER_ITERATIONS} passes: {POWER_ITERATIONS} power iteration as `hdt export`) "
        "gives every K; rel RMSE = sqrt(sum (x - x_K)^2 / sum x^2) over every "
        "texel, channel and condition, against the float16 store. 'file decoded': the half "
        ".btf read back and compared on every condition. rgb: DFMF, UBO2014 colour model 0 "
        "(each linear channel factorized); logluv: colour model 11 (log luminance, chroma / "
        f"luminance factorized, its own sketch of rank {max(KS)} + {OVERSAMPLE}), every K's "
        "half file decoded to linear RGB and compared on every condition; fmf: the FMF1 "
        "layout (`--layout fmf`: one factorization of the (conditions x channels) x texels "
        "matrix, one S*V for the three channels, so fewer bytes at the same K; its own "
        "sketch). Subsampling at the rgb file's bytes (m = the file's bytes / one "
        "condition's, the others interpolated as the analysis does): the greedy ranking's "
        "top m as it is, and the set `hdt analyze --keep m --method greedy` keeps (that top "
        "m refined by exchanges, the default 4 sweeps). float16 row: the store against the "
        f"float32 renders (every 16th condition); load average {_load()}. " + _floor_note(info),
    )


def _floor_note(info: dict) -> str:
    """The rate table's note on the floor columns and the least error at the goal's ratio."""
    g = info["at_goal"]
    at = "; ".join(
        f"{name} K = {k if isinstance(k, int) else '/'.join(map(str, k))}"
        + (f" ({r:.0f}:1): {f:.2%}" if r is not None else ": none")
        for name, (k, r, f) in g.items()
    )
    return (
        "floor: the exact top singular values (benchmarks/rank_floor.py: ARPACK on the "
        f"texel Gram as an operator, {info['floor_s']:.0f} s, the matrices held in float64, "
        f"{info['floor_gb']:.1f} GB; process peak RSS after it {info['floor_rss_gb']:.1f} GB) "
        "give by Eckart-Young the least error of any rank-K factorization of the DFMF "
        "channels / the FMF matrix, so of any file of those layouts in linear values "
        "(rgb, fmf; not logluv or the log dynamic range, decoded non-linearly); the "
        "sketch's error is at or above it. The least error such a file of ratio >= "
        f"{GOAL_RATIO:g}:1 can have (the largest K whose written file keeps that ratio; "
        f"'dfmf split': per-channel K of the largest sum): {at}."
    )
