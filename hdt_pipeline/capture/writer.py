"""Capture files: one image per condition plus the manifest ``capture.json``.

Layout of ``OUT/``
------------------
``tl{theta_light}_pl{phi_light}_tv{theta_view}_pv{phi_view}.{exr|png}``
    one image per condition (Bonn/UTIA naming; angles in degrees, integers
    when integral, else one decimal). EXR: half float, uncompressed, linear Rec.709
    (:data:`~hdt_pipeline.colour_names.LINEAR_REC709`). PNG: 16-bit, sRGB-encoded
    Rec.709 (:data:`~hdt_pipeline.colour_names.SRGB_REC709`), values above 1 clipped.
``capture.json``
    the manifest (``schemas/capture.schema.json``, ``hdt.capture/1``), in
    exactly the format users write for real captures, plus ``generator``:
    the material parameters, seed and radiance convention.

The whole directory is written into a hidden temporary sibling and renamed
into place at the end: a killed run leaves the previous capture or none.
Large captures are spread over worker processes (one per CPU), each rendering
and writing whole batches of views, as writing dominates the cost. A smaller
capture stays in one process, which writes each batch's files in
:data:`WRITE_THREADS` threads while it renders the next batch (OpenImageIO
releases the interpreter while it writes): at most two batches are held (about
:data:`~.render.BATCH_BYTES` each) plus the shadow maps.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import time
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from pathlib import Path

import numba
import numpy as np

from .. import __version__, atomic
from ..colour import convert
from ..colour_names import DEFAULT_CONFIG, LINEAR_REC709
from ..errors import InputError, ParameterError
from ..grids import Grid
from ..grids import grid as named_grid
from ..images import write_image
from ..params import as_dict
from ..progress import ProgressFn, report
from ..schemas import validate
from .materials import MATERIALS
from .params import FORMATS, MAX_WORKERS, CaptureParams
from .render import RADIANCE_CONVENTION, Scene, batches, build_scene, check_conditions, render_batch

MANIFEST = "capture.json"
SCHEMA = "hdt.capture/1"
#: Conditions x pixels from which a capture is spread over worker processes.
PARALLEL_PIXELS = 2**26
#: Metadata of every image; an empty DateTime keeps OpenEXR from stamping the
#: time, so the same capture gives the same bytes.
FILE_METADATA = {"DateTime": "", "Software": f"hdt_pipeline {__version__} capture"}
#: What an EXR capture image adds: its pixels uncompressed. At 128 px, zip took
#: 2.2 of the 3.3 ms of CPU a file cost to write, and 0.7 ms against 0.3 ms to
#: decode in ingest, for files 28 % smaller (72 against 100 kB; docs/pitfalls.md).
EXR_METADATA = {**FILE_METADATA, "compression": "none"}
#: Threads writing the files of one process's batches (while it renders the next batch).
WRITE_THREADS = 2


def angle_text(degrees: float) -> str:
    """An angle for a file name: ``"20"`` when integral (to 1e-4), else ``"22.5"``."""
    rounded = round(float(degrees), 4)
    if rounded == round(rounded):
        return str(round(rounded))
    return f"{degrees:.1f}"


def condition_filename(theta_v: float, phi_v: float, theta_l: float, phi_l: float, ext: str) -> str:
    """Bonn/UTIA style name of a condition given in degrees: ``tl45_pl90_tv0_pv0.exr``."""
    t = angle_text
    return f"tl{t(theta_l)}_pl{t(phi_l)}_tv{t(theta_v)}_pv{t(phi_v)}.{ext}"


def manifest_entries(grid: Grid, ext: str) -> list[dict]:
    """The ``images`` list of the manifest, in condition order (angles in degrees).

    Raises
    ------
    InputError : two conditions would get the same file name (closer than 0.1 deg).
    """
    deg = np.round(np.degrees(grid.conditions), 6)
    entries = [
        {
            "file": condition_filename(tv, pv, tl, pl, ext),
            "theta_view": float(tv),
            "phi_view": float(pv),
            "theta_light": float(tl),
            "phi_light": float(pl),
        }
        for tv, pv, tl, pl in deg
    ]
    if len({e["file"] for e in entries}) != len(entries):
        raise ParameterError(
            "grid", f"grid {grid.name!r} has conditions closer than 0.1 deg (same file names)"
        )
    return entries


def manifest(params: CaptureParams, grid: Grid) -> dict:
    """The manifest document of a capture, validated against ``schemas/capture.schema.json``."""
    fmt = FORMATS[params.format]
    doc = {
        "schema": SCHEMA,
        "colorspace": fmt.colorspace,
        "ocio_config": DEFAULT_CONFIG,
        "material": params.material,
        "grid": grid.name,
        "generator": {
            "name": "hdt_pipeline.capture",
            "version": __version__,
            "material": params.material,
            "params": as_dict(MATERIALS[params.material]),
            "seed": params.seed,
            "size": params.size,
            "file_dtype": fmt.dtype,
            "radiance": RADIANCE_CONVENTION,
        },
        "images": manifest_entries(grid, fmt.ext),
    }
    validate(doc, "capture", MANIFEST)
    return doc


def _check_out(out_dir: Path) -> None:
    """Refuse to replace anything but an earlier capture."""
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(str(out_dir), "exists and is not a directory", field="--out")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not (out_dir / MANIFEST).is_file():
        raise InputError(
            str(out_dir),
            f"exists, is not empty and holds no {MANIFEST}; refusing to replace it",
            field="--out",
        )


def _rendered(scene: Scene, index: np.ndarray, fmt: str) -> tuple[np.ndarray, float]:
    """Conditions ``index`` rendered and encoded for ``fmt``: (n, S, S, C) float32, seconds."""
    t0 = time.perf_counter()
    images = render_batch(scene, index)
    ff = FORMATS[fmt]
    if ff.colorspace != LINEAR_REC709:
        images = convert(images, LINEAR_REC709, ff.colorspace)
    return images, time.perf_counter() - t0


def _write_file(path: Path, image: np.ndarray, fmt: str) -> float:
    """Write one capture image (S, S, C) float32 in place; returns the seconds it took."""
    t0 = time.perf_counter()
    ff = FORMATS[fmt]
    meta = EXR_METADATA if ff.ext == "exr" else FILE_METADATA
    write_image(path, image, ff.colorspace, ff.dtype, attributes=meta, in_place=True)
    return time.perf_counter() - t0


def _write_batch(
    scene: Scene, index: np.ndarray, names: list[str], tmp: Path, fmt: str
) -> tuple[int, float, float]:
    """Render conditions ``index`` and write them as ``tmp / names[k]`` (a worker's batch).

    Returns (conditions written, render seconds, write seconds).
    """
    images, render_s = _rendered(scene, index, fmt)
    write_s = sum(_write_file(tmp / n, img, fmt) for n, img in zip(names, images, strict=True))
    return index.size, render_s, write_s


def _overlapped(scene: Scene, work, names: list[str], tmp: Path, fmt: str):
    """One process's capture: each batch's files written by :data:`WRITE_THREADS` threads
    while the next batch renders. Yields (conditions written, render s, write s summed over
    the threads) per batch, once its files are all written."""
    with ThreadPoolExecutor(WRITE_THREADS) as writers:
        pending: list[Future] = []
        for index in work:
            images, render_s = _rendered(scene, index, fmt)
            if pending:
                yield len(pending), 0.0, sum(f.result() for f in pending)
            pending = [
                writers.submit(_write_file, tmp / names[k], img, fmt)
                for k, img in zip(index, images, strict=True)
            ]
            yield 0, render_s, 0.0
        yield len(pending), 0.0, sum(f.result() for f in pending)


#: the scene of a worker process, set once by :func:`_init_worker`
_WORKER: dict[str, Scene] = {}


def _init_worker(material: str, grid: Grid, size: int, seed: int) -> None:
    numba.set_num_threads(1)  # one process per core; no oversubscription
    _WORKER["scene"] = build_scene(material, grid, size, seed)


def _pool_task(
    index: np.ndarray, names: list[str], tmp: Path, fmt: str
) -> tuple[int, float, float]:
    return _write_batch(_WORKER["scene"], index, names, tmp, fmt)


def _default_workers(n: int, size: int) -> int:
    if n * size * size < PARALLEL_PIXELS:
        return 1
    return max(1, min(MAX_WORKERS, os.cpu_count() or 1))


def capture(params: CaptureParams, out_dir: str | Path, progress: ProgressFn | None = None) -> dict:
    """Render ``params.material`` under every condition of ``params.grid``: images + manifest.

    A procedural capture has no input: the material, grid, size, format and seed
    are all parameters (:class:`~.params.CaptureParams`).

    Parameters
    ----------
    params : what to render and how (``workers``: processes, the files do not depend on it)
    out_dir : directory to create (an earlier capture there is replaced)
    progress : optional callback ``(done, total, message)``

    Returns
    -------
    dict : the JSON-ready summary (conditions, out, seconds, conditions_per_second,
    render/write seconds summed over workers ...).
    """
    t0 = time.perf_counter()
    g = named_grid(params.grid)
    material, size, fmt, seed = params.material, params.size, params.format, params.seed
    check_conditions(g.conditions, "grid")
    out_dir = Path(out_dir)
    _check_out(out_dir)
    doc = manifest(params, g)
    names = [e["file"] for e in doc["images"]]
    work = batches(g, size)
    n_workers = params.workers or _default_workers(g.n, size)
    done, render_s, write_s = 0, 0.0, 0.0
    report(progress, 0, g.n, "capture")
    with atomic.writing(out_dir, folder=True) as tmp:
        if n_workers == 1:
            scene = build_scene(material, g, size, seed)
            for count, r_s, w_s in _overlapped(scene, work, names, tmp, fmt):
                done, render_s, write_s = done + count, render_s + r_s, write_s + w_s
                report(progress, done, g.n, "capture")
        else:
            pool = ProcessPoolExecutor(
                n_workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_worker,
                initargs=(material, g, size, seed),
            )
            try:
                futures = [
                    pool.submit(_pool_task, i, [names[k] for k in i], tmp, fmt) for i in work
                ]
                for f in as_completed(futures):
                    count, r_s, w_s = f.result()
                    done, render_s, write_s = done + count, render_s + r_s, write_s + w_s
                    report(progress, done, g.n, "capture")
            finally:
                pool.shutdown(wait=True, cancel_futures=True)
        (tmp / MANIFEST).write_text(json.dumps(doc, indent=1) + "\n")
    seconds = time.perf_counter() - t0
    return {
        "material": material,
        "grid": g.name,
        "size": int(size),
        "format": fmt,
        "seed": int(seed),
        "colorspace": FORMATS[fmt].colorspace,
        "conditions": g.n,
        "out": str(out_dir),
        "manifest": str(out_dir / MANIFEST),
        "workers": n_workers,
        "seconds": round(seconds, 3),
        "render_seconds": round(render_s, 3),
        "write_seconds": round(write_s, 3),
        "conditions_per_second": round(g.n / seconds, 1),
    }
