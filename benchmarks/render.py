"""Benchmark of ``hdt render``: accuracy against the capture oracle, pixel filtering, speed.

Accuracy
    Stores captured from the procedural oracle
    (:func:`hdt_pipeline.capture.render_conditions`) of the glossy ``lacquer``
    (Lambert plus a GGX lobe of roughness 0.35 on an almost flat print) on ring
    grids of several densities, among them ``rings61`` (theta 0 and 15-75 deg in
    15 deg steps, phi every 30 deg: the coarse ring grid of issue #22, 3,721
    conditions). Random conditions *off* the grid (theta up to 60 degrees) are
    evaluated through the renderer's own lookup
    (:func:`hdt_pipeline.lookup.shading.evaluate`: taps, store read, gather and
    bilinear filter at texel centres) and compared with the oracle rendered at
    exactly those conditions: relative RMSE ``sqrt(sum (ours - oracle)^2 / sum
    oracle^2)`` overall and over the conditions in the specular peak (half-vector
    within 10 deg of the normal), and the bias ``sum (ours - oracle) / sum oracle``,
    per interpolation mode, with the lookup time (the queries evaluated
    ``QUERY_BATCH`` at a time). The ratio of cubic's error to barycentric's comes
    with its bootstrap standard error over the queries: a few near-mirror queries
    hold much of the squared error, so a small query set gives a noisy ratio.

Bias
    The bias of the table's queries comes with its bootstrap standard error over
    them (a query's signed error is large next to the mean: 600 queries leave
    nearest's bias uncertain by about 0.8 %). So that the check can decide, the
    bias is estimated again over ``BIAS_QUERIES`` more queries of the same
    distribution from the conditions' mean images: the lookup is linear in the
    texels, so the mean of its image is the blend of the taps' mean images times
    the query's cosine (exact but for the clamp at 0, which the table's queries
    show moves the bias by less than 1e-5), against the oracle's mean image. A
    mode's bias is within ``MAX_BIAS`` only if ``|bias| + 2 s.e.`` is. The same
    estimate over queries uniform in solid angle (the table's are uniform in theta,
    ``1 / sin theta`` denser near the normal per steradian) shows how much the
    bias depends on where the queries are.

Turn fraction
    ``cubic`` turns the view with each light tap by a fraction of the tap's azimuth
    step (:mod:`hdt_pipeline.lookup.rings`): its error at 0 (``cubic-absolute``'s
    interpolant), the default and 1, for the glossy lacquer and the textured
    leather, weave and towel on the medium grid, against their oracles as above.

Pixel filtering
    The demo's towel (128 px, coarse grid) on the demo cushion, rendered at 256 x 256
    with 1, 4 and 16 samples a pixel against the 1024 x 1024 one-sample render
    box-filtered down to 256: relative RMSE and time; and the same errors with the
    texture removed (each condition's image replaced by its mean): the part that a
    filtered tile gather could not remove, which bounds what it could gain.

Speed
    A UV sphere of >= 100k triangles mapped with ``hdt map`` (one distant light),
    rendered at 1024 x 1024 (512 x 512 with ``--quick``), one sample a pixel, with
    each interpolation mode; cold = the first frame in the process, warm = the best
    of the next ones. The fraction of conditions read is reported. Baselines in the
    same run: ``nearest``, and ``barycentric`` for ``cubic`` and ``cubic-absolute``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from hdt_pipeline.capture import capture_store, render_conditions, store_from_texels
from hdt_pipeline.grids import Grid, product_grid, to_vector
from hdt_pipeline.progress import ProgressFn, report
from hdt_pipeline.store import open_store

from . import BenchResult, Table

MATERIAL = "lacquer"
MODES = ("nearest", "idw", "barycentric", "cubic-absolute", "cubic")
#: Frame-time target of the issue, seconds, warm, for the full-size frame.
TARGET_SECONDS = 1.0
#: cubic's error at most this fraction of barycentric's on the coarse ring grid (goal).
CUBIC_ERROR_RATIO = 0.4
#: cubic's frame time at most this multiple of barycentric's.
CUBIC_TIME_RATIO = 3.0
#: the largest bias (mean signed error / mean) of any mode (goal).
MAX_BIAS = 0.005
#: half-vector within this angle of the normal: the specular peak.
PEAK_DEG = 10.0
#: The coarse ring grid of the issue: theta 0 and 15..75 by 15, phi every 30 degrees.
RINGS61 = "rings61"
#: Off-grid queries evaluated in one lookup call (each a whole image of samples).
QUERY_BATCH = 128
#: Bootstrap resamples of the queries for the standard error of the error ratio.
BOOTSTRAP = 200
#: Queries of the bias estimate from mean images (full run; a quarter with --quick).
BIAS_QUERIES = 20000
#: Seed of the bias's bootstrap draws and queries (apart: the table's queries stay put).
BIAS_SEED = 23
#: Queries a batch of the mean-image estimate (cubic's 256 taps each).
BIAS_BATCH = 2000


def _rings61() -> Grid:
    theta = np.radians([0.0] + [t for t in (15, 30, 45, 60, 75) for _ in range(12)])
    phi = np.radians([0.0] + [30.0 * k for _ in range(5) for k in range(12)])
    dirs = np.stack([theta, phi], axis=1)
    return product_grid(dirs, dirs, RINGS61)


def _bench_store(path: Path, name: str, size: int) -> Path:
    """A store of the lacquer on a named grid or on ``rings61``."""
    if name != RINGS61:
        return capture_store(path, MATERIAL, name, size)
    g = _rings61()
    return store_from_texels(path, g.conditions, render_conditions(MATERIAL, g.conditions, size))


def _off_grid_queries(
    n: int, light_only: bool, rng: np.random.Generator, solid_angle: bool = False
) -> np.ndarray:
    """(n, 4) random conditions, theta <= 60 deg: uniform in theta and phi, or
    (``solid_angle``) uniform over that cap of the hemisphere."""
    if solid_angle:
        theta = np.arccos(rng.uniform(np.cos(np.radians(60)), 1.0, (2, n)))
    else:
        theta = rng.uniform(0, np.radians(60), (2, n))
    q = np.stack([theta, rng.uniform(0, 2 * np.pi, (2, n))], -1)
    cond = np.concatenate([q[0], q[1]], axis=1)
    if light_only:
        cond[:, :2] = 0.0
    return cond


def _in_peak(cond: np.ndarray) -> np.ndarray:
    """(n,) bool: the half-vector of each condition within PEAK_DEG of the normal."""
    h = to_vector(cond[:, 0], cond[:, 1]) + to_vector(cond[:, 2], cond[:, 3])
    return h[:, 2] / np.linalg.norm(h, axis=1) >= np.cos(np.radians(PEAK_DEG))


def _errors(est: np.ndarray, truth: np.ndarray, peak: np.ndarray) -> tuple[float, float, float]:
    """Relative RMSE overall and in the peak, and the bias."""
    diff = est.astype(np.float64) - truth
    rel = float(np.sqrt(np.sum(diff**2) / np.sum(truth.astype(np.float64) ** 2)))
    rel_peak = float(np.sqrt(np.sum(diff[peak] ** 2) / np.sum(truth[peak].astype(np.float64) ** 2)))
    return rel, rel_peak, float(diff.sum() / truth.sum())


def _ratio_and_error(
    est: np.ndarray, base: np.ndarray, truth: np.ndarray, rng: np.random.Generator
) -> tuple[float, float]:
    """rel RMSE of ``est`` over that of ``base`` (images (q, ...) of q queries), and its
    bootstrap standard error over the queries (BOOTSTRAP resamples)."""
    axes = tuple(range(1, truth.ndim))
    e = np.sum((est.astype(np.float64) - truth) ** 2, axis=axes)
    b = np.sum((base.astype(np.float64) - truth) ** 2, axis=axes)
    draws = rng.integers(0, e.size, (BOOTSTRAP, e.size))
    boot = np.sqrt(e[draws].sum(axis=1) / b[draws].sum(axis=1))
    return float(np.sqrt(e.sum() / b.sum())), float(boot.std())


def _ratio_of_sums(num: np.ndarray, den: np.ndarray, draws: np.ndarray) -> tuple[float, float]:
    """``sum(num) / sum(den)`` of per-query values (q,) and its bootstrap standard
    error over the queries (``draws`` (B, q) int resampled query indices)."""
    boot = num[draws].sum(axis=1) / den[draws].sum(axis=1)
    return float(num.sum() / den.sum()), float(boot.std())


def _image_sums(images: np.ndarray) -> np.ndarray:
    """(q,) float64 sum of each query's image (q, ...)."""
    return np.sum(images, axis=tuple(range(1, images.ndim)), dtype=np.float64)


def _condition_means(store) -> np.ndarray:
    """(n,) float64 each condition's texels summed over channels, averaged over pixels,
    times its tap gain (the value the lookup blends), read in chunks."""
    from hdt_pipeline.lookup.gains import tap_gains
    from hdt_pipeline.store import read_conditions

    rows = np.arange(store.n)
    means = np.concatenate(
        [
            np.asarray(read_conditions(store, part), np.float64).mean(axis=(1, 2)).sum(axis=1)
            for part in np.array_split(rows, -(-store.n // 2048))
        ]
    )
    return means * tap_gains(store.conditions)


def _mean_lookup(method, gained_means: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """(q,) the mean over pixels of the lookup's image at ``queries`` (q, 4), channels
    summed, unclamped: the taps' blend of ``gained_means`` (:func:`_condition_means`)
    times the query light's cosine (the lookup is linear in the texels)."""
    out = []
    for q in np.array_split(queries, -(-queries.shape[0] // BIAS_BATCH)):
        idx, w = method.taps(to_vector(q[:, 0], q[:, 1]), to_vector(q[:, 2], q[:, 3])[:, None])
        out.append(np.cos(q[:, 2]) * np.einsum("qk,qk->q", w[:, 0], gained_means[idx[:, 0]]))
    return np.concatenate(out)


def _oracle_means(queries: np.ndarray, size: int, material=MATERIAL) -> np.ndarray:
    """(q,) the oracle's image of ``material`` (a name or its parameters) at each query,
    channels summed, averaged over pixels."""
    return np.concatenate(
        [
            _image_sums(render_conditions(material, q, size)) / (size * size)
            for q in np.array_split(queries, -(-queries.shape[0] // BIAS_BATCH))
        ]
    )


def _lookup(store, method, queries: np.ndarray, size: int) -> np.ndarray:
    """Images (q, size, size, C) of store conditions looked up at ``queries`` (q, 4),
    texel centres, through the renderer's lookup, QUERY_BATCH queries a call."""
    from hdt_pipeline.lookup.shading import evaluate
    from hdt_pipeline.tiles import identity_map

    centres = (np.arange(size) + 0.5) / size
    ss, tt = np.meshgrid(centres, 1.0 - centres)
    st = np.stack([ss.ravel(), tt.ravel()], axis=1)
    m = st.shape[0]
    out = []
    for q in np.array_split(queries, -(-queries.shape[0] // QUERY_BATCH)):
        n = q.shape[0]
        view = np.repeat(to_vector(q[:, 0], q[:, 1]), m, axis=0)
        light = np.repeat(to_vector(q[:, 2], q[:, 3]), m, axis=0)[:, None]
        values, _ = evaluate(
            store,
            identity_map(size, size),
            method,
            np.tile(st, (n, 1)),
            view,
            light,
            np.ones((n * m, 1, store.shape[2])),
        )
        out.append(values.reshape(n, size, size, -1))
    return np.concatenate(out)


def _large_biases(methods: dict, means: np.ndarray, queries: np.ndarray, size: int, rng):
    """mode -> (bias, s.e.) at ``queries`` (q, 4) from the conditions' gained mean
    images ``means`` (:func:`_condition_means`, :func:`_mean_lookup`), against the
    oracle's mean images; the standard error over BOOTSTRAP resamples of the queries."""
    truth = _oracle_means(queries, size)
    draws = rng.integers(0, queries.shape[0], (BOOTSTRAP, queries.shape[0]))
    return {
        mode: _ratio_of_sums(_mean_lookup(method, means, queries) - truth, truth, draws)
        for mode, method in methods.items()
    }


def accuracy_table(quick: bool, workdir: Path, progress: ProgressFn | None) -> tuple[Table, dict]:
    """Relative error, peak error and bias (with its standard errors) vs mode vs grid."""
    from hdt_pipeline.lookup.conditions import build_interpolation

    size = 16 if quick else 32
    n_queries = 300 if quick else 600
    n_large = BIAS_QUERIES if size > 16 else BIAS_QUERIES // 4
    grids = (
        ["coarse", RINGS61]
        if quick
        else ["medium-light", "coarse", RINGS61, "medium", "ubo81", "paper127"]
    )
    rng = np.random.default_rng(7)
    bias_rng = np.random.default_rng(BIAS_SEED)  # apart, so rng's query sets stay put
    rows, ratios, absolute, large, sphere, clamp = [], {}, {}, {}, {}, 0.0
    for i, name in enumerate(grids):
        report(progress, i, len(grids), f"accuracy {name}")
        store = open_store(_bench_store(workdir / f"{name}.hdt", name, size))
        light_only = name.endswith("-light")
        queries = _off_grid_queries(n_queries, light_only, rng)
        truth = render_conditions(MATERIAL, queries, size)
        truth_sums = _image_sums(truth)
        peak = _in_peak(queries)
        draws = bias_rng.integers(0, n_queries, (BOOTSTRAP, n_queries))
        means = _condition_means(store)
        methods = {mode: build_interpolation(mode, store.conditions) for mode in MODES}
        for out, solid_angle in ((large, False), (sphere, True)):
            fresh = _off_grid_queries(n_large, light_only, bias_rng, solid_angle)
            out[name] = _large_biases(methods, means, fresh, size, bias_rng)
        images = {}
        for mode, method in methods.items():
            t0 = time.perf_counter()
            images[mode] = _lookup(store, method, queries, size)
            seconds = time.perf_counter() - t0
            errors = _errors(images[mode], truth, peak)
            diff = _image_sums(images[mode]) - truth_sums
            _, bias_se = _ratio_of_sums(diff, truth_sums, draws)
            unclamped = _mean_lookup(method, means, queries) * size * size - truth_sums
            clamp = max(clamp, abs(unclamped.sum() / truth_sums.sum() - errors[2]))
            ms = seconds / n_queries * 1000
            rows.append([name, store.n, mode, *errors, bias_se, *large[name][mode], ms])
        ratios[name] = _ratio_and_error(images["cubic"], images["barycentric"], truth, rng)
        absolute[name] = _ratio_and_error(
            images["cubic-absolute"], images["barycentric"], truth, rng
        )
    within = {
        f"{g} {m}": abs(b) + 2 * e <= MAX_BIAS
        for g, per in large.items()
        for m, (b, e) in per.items()
    }
    beyond = [
        f"{g} {m} {b:+.2%}"
        for g, per in large.items()
        for m, (b, e) in per.items()
        if abs(b) - 2 * e > MAX_BIAS
    ]
    table = Table(
        title=f"render: BTF error off the grid vs the oracle ({MATERIAL}: Lambert + GGX "
        f"roughness 0.35, {size} px, {n_queries} random conditions, theta <= 60 deg)",
        columns=[
            "grid",
            "conditions",
            "interp",
            "rel RMSE",
            "rel RMSE peak",
            "bias",
            "bias s.e.",
            f"bias, {n_large} queries",
            "its s.e.",
            "ms/query",
        ],
        rows=rows,
        note="Evaluated through the renderer's lookup (taps, store read, source map, bilinear, "
        f"the cosine factored out), {QUERY_BATCH} queries a call. Peak: half-vector within "
        f"{PEAK_DEG:g} deg of the normal. Bias: sum(ours - oracle) / sum(oracle), s.e. its "
        f"bootstrap standard error over the queries; 'bias, {n_large} queries': the same "
        "over fresh queries of the same distribution, from the conditions' mean images "
        "(the lookup's mean image is the blend of its taps' mean images; the clamp at 0, "
        f"which this leaves out, moves the table's biases by at most {clamp:.1e}). "
        f"Within {MAX_BIAS:.1%} means |bias| + 2 s.e. within it ({n_large} queries): "
        f"{sum(within.values())} of {len(within)}; beyond it by more than 2 s.e.: "
        + (", ".join(beyond) or "none")
        + f". The same bias over {n_large} queries uniform in solid angle (theta <= 60 deg): "
        + "; ".join(
            f"{g} " + ", ".join(f"{m} {b:+.2%} +- {e:.2%}" for m, (b, e) in per.items())
            for g, per in sphere.items()
        )
        + ". cubic / barycentric rel RMSE (bootstrap standard error over the queries): "
        + ", ".join(f"{k} {r:.2f} +- {e:.2f}" for k, (r, e) in ratios.items())
        + "; cubic-absolute / barycentric: "
        + ", ".join(f"{k} {r:.2f} +- {e:.2f}" for k, (r, e) in absolute.items())
        + ". `-light` grids keep the view at the normal.",
    )
    checks = {
        f"cubic rel RMSE <= {CUBIC_ERROR_RATIO:g} x barycentric on {RINGS61}": ratios[RINGS61][0]
        <= CUBIC_ERROR_RATIO,
        "cubic rel RMSE below barycentric on every grid": all(r < 1.0 for r, _ in ratios.values()),
        f"|bias| + 2 s.e. <= {MAX_BIAS:.1%} for every mode and grid ({n_large} queries)": all(
            within.values()
        ),
    }
    return table, checks


#: Materials of the turn-fraction table (the glossy one and the textured ones).
TURN_MATERIALS = ("lacquer", "leather", "weave", "towel")
#: cubic's turn fractions compared (0: cubic-absolute's interpolant; the default between).
TURNS = (0.0, 0.5, 1.0)


def turn_table(quick: bool, workdir: Path, progress: ProgressFn | None) -> tuple[Table, dict]:
    """cubic's error vs the fraction of each light tap's turn given to the view, per
    material, on the medium grid: what the relative-azimuth rule gains at the
    specular peak and costs where a texture depends on the view's own azimuth."""
    from hdt_pipeline.grids import grid_from_conditions
    from hdt_pipeline.lookup.rings import TURN_FRACTION, Cubic

    size = 8 if quick else 16
    n_queries = 150 if quick else 300
    rng = np.random.default_rng(11)
    queries = _off_grid_queries(n_queries, False, rng)
    peak = _in_peak(queries)
    rows, errors = [], {}
    for i, material in enumerate(TURN_MATERIALS):
        report(progress, i, len(TURN_MATERIALS), f"turn {material}")
        store = open_store(
            capture_store(workdir / f"turn-{material}.hdt", material, "medium", size)
        )
        truth = render_conditions(material, queries, size)
        grid = grid_from_conditions(store.conditions)
        for turn in TURNS:
            images = _lookup(store, Cubic.build(grid, turn), queries, size)
            errors[material, turn] = _errors(images, truth, peak)
            rows.append([material, turn, *errors[material, turn]])
    table = Table(
        title=f"render: cubic's turn fraction (the view turned by this fraction of each light "
        f"tap's azimuth step) per material, medium grid, {size} px, {n_queries} random "
        "conditions, theta <= 60 deg",
        columns=["material", "turn", "rel RMSE", "rel RMSE peak", "bias"],
        rows=rows,
        note=f"turn 0 is cubic-absolute's interpolant, {TURN_FRACTION:g} the default (cubic). "
        "lacquer: Lambert + GGX 0.35 on an almost flat print (its peak turns with the light); "
        "leather, weave, towel: relief whose shadows and masking depend on the view's own "
        "azimuth. Same lookup as the accuracy table.",
    )

    def err(material, turn):
        return errors[material, turn][0]

    checks = {
        f"cubic (turn {TURN_FRACTION:g}) no worse than turn 0 or 1 on every material by more "
        "than 5 %": all(
            err(m, TURN_FRACTION) <= 1.05 * min(err(m, 0.0), err(m, 1.0)) for m in TURN_MATERIALS
        ),
    }
    return table, checks


def _flat_store(path: Path, store) -> Path:
    """The store with every condition's image replaced by its mean: no texture to alias."""
    from hdt_pipeline.store import read_conditions

    texels = read_conditions(store, np.arange(store.n))
    flat = np.broadcast_to(texels.mean(axis=(1, 2), keepdims=True), texels.shape)
    return store_from_texels(path, store.conditions, np.ascontiguousarray(flat))


def _rel(diff: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt(np.sum(diff**2) / np.sum(ref.astype(np.float64) ** 2)))


def _filtering_errors(scene, store, size: int, factor: int, samples: tuple):
    """rel RMSE against the ``factor`` x one-sample render box-filtered down, over all
    pixels and over the interior ones (fully covered in the reference), and warm
    seconds, of ``size`` renders at each number of ``samples`` a pixel."""
    from hdt_pipeline.render import RenderParams, render_scene

    big = size * factor
    ref, _ = render_scene(scene, store, RenderParams(big, big, samples=1))
    ref = ref.reshape(size, factor, size, factor, 4).mean(axis=(1, 3))
    inside = ref[..., 3] == 1.0
    ref = ref[..., :3]
    errors, interior, seconds = {}, {}, {}
    for n in samples:
        render_scene(scene, store, RenderParams(size, size, samples=n))  # warm
        t0 = time.perf_counter()
        image, _ = render_scene(scene, store, RenderParams(size, size, samples=n))
        seconds[n] = time.perf_counter() - t0
        diff = image[..., :3].astype(np.float64) - ref
        errors[n] = _rel(diff, ref)
        interior[n] = _rel(diff[inside], ref[inside])
    return errors, interior, seconds


def filtering_table(quick: bool, workdir: Path, progress: ProgressFn | None) -> tuple[Table, dict]:
    """Supersampling: error against a 4x box-filtered render, and time, vs samples; the
    same with the texture removed (what no filtering of the tile gather can fix)."""
    from hdt_pipeline.asset import Light, read_asset
    from hdt_pipeline.mapping import MapParams, map_mesh

    size = 64 if quick else 256
    factor = 4
    samples = (1, 4, 16)
    store_path = capture_store(workdir / "towel.hdt", "towel", "coarse", 64 if quick else 128)
    asset = workdir / "cushion.usda"
    map_mesh(
        Path(__file__).resolve().parents[1] / "examples" / "meshes" / "cushion.obj",
        store_path,
        MapParams(
            camera_pos=(0.0, 0.42, 0.78),
            camera_target=(0.0, 0.0, 0.0),
            fov=40.0,
            tile_size=0.8,
            bake_size=16,
            lights=(Light("distant", (0.45, 0.8, 0.4), 4.0),),
        ),
        asset,
    )
    scene, store = read_asset(asset), open_store(store_path)
    report(progress, 0, 2, "filtering, textured")
    errors, interior, seconds = _filtering_errors(scene, store, size, factor, samples)
    report(progress, 1, 2, "filtering, texture removed")
    flat = open_store(_flat_store(workdir / "towel-flat.hdt", store))
    flat_errors, flat_interior, _ = _filtering_errors(scene, flat, size, factor, samples)
    rows = [
        [n, errors[n], flat_errors[n], interior[n], flat_interior[n], seconds[n]] for n in samples
    ]
    big = size * factor

    def rest(a: dict, b: dict) -> str:
        return ", ".join(f"{n} spp {np.sqrt(max(a[n] ** 2 - b[n] ** 2, 0.0)):.4f}" for n in samples)

    table = Table(
        title=f"render: pixel filtering, the demo towel (coarse grid) on the demo cushion, "
        f"{size}x{size}, the default interp",
        columns=[
            "samples",
            f"rel RMSE vs {big}x{big} box-filtered",
            "the same, texture removed",
            "interior pixels",
            "interior, texture removed",
            "warm s",
        ],
        rows=rows,
        note="Samples: stratified, one at the centre of each of s x s sub-squares, box filter. "
        "Texture removed: every condition's image replaced by its mean (same scene, its own "
        "reference), so what remains is the silhouettes and the angles across a pixel: the "
        "error a filtered tile gather (a per-condition pyramid) could not remove. Interior: "
        "the pixels fully covered in the reference. At most such a filter removes "
        "sqrt(textured^2 - removed^2), over all pixels: "
        + rest(errors, flat_errors)
        + "; over the interior: "
        + rest(interior, flat_interior)
        + ".",
    )
    return table, {"4 samples halve the 1-sample filtering error": errors[4] <= 0.5 * errors[1]}


def uv_sphere(rings: int, segments: int, tiles: float):
    """A unit UV sphere, Y up, outward-facing triangles.

    Returns points (V, 3), triangles (F, 3) int, per-vertex st (V, 2) in tile units
    (2 x ``tiles`` around, ``tiles`` pole to pole; the seam column is duplicated).
    The points are also the unit normals.
    """
    theta = np.linspace(0.0, np.pi, rings + 1)
    phi = np.linspace(0.0, 2 * np.pi, segments + 1)
    tt, pp = np.meshgrid(theta, phi, indexing="ij")
    pts = np.stack([np.sin(tt) * np.cos(pp), np.cos(tt), -np.sin(tt) * np.sin(pp)], -1)
    st = np.stack([pp / (2 * np.pi) * 2 * tiles, (1 - tt / np.pi) * tiles], -1)
    idx = np.arange((rings + 1) * (segments + 1)).reshape(rings + 1, segments + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])
    return pts.reshape(-1, 3), faces, st.reshape(-1, 2)


def write_obj(path: Path, points: np.ndarray, faces: np.ndarray, st: np.ndarray) -> Path:
    """A triangle mesh with per-vertex UVs as OBJ (``f v/vt``, 1-based)."""
    with open(path, "w") as f:
        np.savetxt(f, points, fmt="v %.7f %.7f %.7f")
        np.savetxt(f, st, fmt="vt %.7f %.7f")
        np.savetxt(f, np.repeat(faces + 1, 2, axis=1), fmt="f %d/%d %d/%d %d/%d")
    return path


def speed_table(quick: bool, workdir: Path, progress: ProgressFn | None) -> tuple[Table, dict]:
    """Frame times of a >= 100k-triangle sphere per interpolation mode."""
    from hdt_pipeline.asset import Light, read_asset
    from hdt_pipeline.mapping import MapParams, map_mesh
    from hdt_pipeline.render import RenderParams, render_scene

    size = 512 if quick else 1024
    store_path = capture_store(workdir / "speed.hdt", "towel", "medium", 32)
    points, faces, st = uv_sphere(200, 256, 4.0)
    n_tri = int(faces.shape[0])
    write_obj(workdir / "sphere.obj", points, faces, st)
    asset = workdir / "sphere.usda"
    map_mesh(
        workdir / "sphere.obj",
        store_path,
        MapParams(
            camera_pos=(0.0, 0.6, 2.9),
            fov=45.0,
            bake_size=64,
            lights=(Light("distant", (1.0, 1.0, 1.0)),),
        ),
        asset,
    )
    scene = read_asset(asset)
    store = open_store(store_path)
    rows, times = [], {}
    for i, mode in enumerate(MODES):
        report(progress, i, len(MODES), f"speed {mode}")
        params = RenderParams(width=size, height=size, interp=mode, samples=1)
        t0 = time.perf_counter()
        _, stats = render_scene(scene, store, params)
        cold = time.perf_counter() - t0
        warm = []
        for _ in range(2 if quick else 3):
            t0 = time.perf_counter()
            _, stats = render_scene(scene, store, params)
            warm.append(time.perf_counter() - t0)
        times[mode] = min(warm)
        steps = ", ".join(f"{k} {v * 1000:.0f}" for k, v in stats["seconds"].items())
        rows.append(
            [
                mode,
                cold,
                min(warm),
                stats["pixels_covered"],
                f"{stats['conditions_read']} / {stats['conditions_total']}",
                stats["conditions_read"] / stats["conditions_total"],
                steps,
            ]
        )
    ratio = times["cubic"] / times["barycentric"]
    ratio_absolute = times["cubic-absolute"] / times["barycentric"]
    checks = {
        "conditions read < total (barycentric)": rows[MODES.index("barycentric")][5] < 1.0,
        f"cubic frame <= {CUBIC_TIME_RATIO:g} x barycentric": ratio <= CUBIC_TIME_RATIO,
    }
    if not quick:
        checks[f"1024x1024 barycentric frame of {n_tri} triangles <= {TARGET_SECONDS:g} s warm"] = (
            times["barycentric"] <= TARGET_SECONDS
        )
    table = Table(
        title=f"render: frame time, {size}x{size}, one sample a pixel, UV sphere of {n_tri} "
        "triangles, one distant light, towel on the medium grid (3025 conditions, 32 px)",
        columns=[
            "interp",
            "cold s",
            "warm s",
            "pixels",
            "conditions read",
            "fraction read",
            "warm steps (ms)",
        ],
        rows=rows,
        note=f"barycentric / nearest warm time: {times['barycentric'] / times['nearest']:.2f}; "
        f"cubic / barycentric: {ratio:.2f}; cubic-absolute / barycentric: "
        f"{ratio_absolute:.2f}. Cold = first frame of the process (kernels loaded "
        "from numba's cache, store read).",
    )
    return table, checks


def run(quick: bool, workdir: Path, progress: ProgressFn | None = None) -> BenchResult:
    acc, checks = accuracy_table(quick, workdir, progress)
    turns, turn_checks = turn_table(quick, workdir, progress)
    filtering, filter_checks = filtering_table(quick, workdir, progress)
    speed, speed_checks = speed_table(quick, workdir, progress)
    return BenchResult(
        stage="render",
        tables=[acc, turns, filtering, speed],
        checks={**checks, **turn_checks, **filter_checks, **speed_checks},
    )
