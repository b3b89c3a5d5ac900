"""The peers of the synthesis benchmark: other synthesizers run on the same 8-bit RGB job.

Resynthesizer (``resynthesizer`` on PyPI, in the ``bench`` extra) and, when it is
on ``PATH``, Embark's ``texture-synthesis-cli``. Both copy exemplar pixels, so
their tiles get a source map recovered from the pixels
(:func:`recover_source_map`) and are scored like ours.
"""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

from hdt_pipeline.colour import convert
from hdt_pipeline.colour_names import LINEAR_REC709, SRGB_REC709
from hdt_pipeline.images import read_image, write_image

from ._peer_kernels import recover_sources


def srgb8(linear: np.ndarray) -> np.ndarray:
    enc = convert(np.ascontiguousarray(linear, np.float32), LINEAR_REC709, SRGB_REC709)
    return np.clip(np.round(enc * 255.0), 0, 255).astype(np.uint8)


def linear(srgb8: np.ndarray) -> np.ndarray:
    enc = np.ascontiguousarray(srgb8.astype(np.float32) / 255.0)
    return convert(enc, SRGB_REC709, LINEAR_REC709)


#: The windows :func:`recover_source_map` compares are (2 RECOVER_RADIUS + 1)^2 texels.
RECOVER_RADIUS = 2


def recover_source_map(exemplar: np.ndarray, tile: np.ndarray) -> tuple[np.ndarray, float]:
    """Source map of a tile whose pixels are copies of exemplar pixels (8-bit RGB).

    For each tile pixel, of every exemplar pixel of exactly its colour, the one whose
    5 x 5 window agrees with the tile pixel's on the most pixels; ties go to the
    continuation of the left or upper neighbour's source
    (:func:`~._peer_kernels.recover_sources`). Pixels of a colour the exemplar lacks
    map to (0, 0).

    A grey exemplar of 128 x 128 has about 64 pixels of each level, so a single
    pixel says little about where it came from: the window decides. On our own tiles,
    whose maps are known, this finds 97-98 % of the sources; the first form (4
    neighbours, at most 64 candidates) found 52-55 %, and its broken runs made the
    peer's seams look 9x worse and its copies vanish (BENCHMARKS.md, synthesize,
    eighth pass).

    Returns
    -------
    smap : (Ho, Wo, 2) int32
    exact : fraction of tile pixels whose colour occurs in the exemplar
    """
    code_ex = (exemplar.astype(np.int64) * [65536, 256, 1]).sum(-1)
    code_t = (tile.astype(np.int64) * [65536, 256, 1]).sum(-1)
    by_code = np.argsort(code_ex.ravel(), kind="stable")
    sorted_codes = code_ex.ravel()[by_code]
    first = np.searchsorted(sorted_codes, code_t, "left")
    count = np.searchsorted(sorted_codes, code_t, "right") - first
    smap = recover_sources(code_ex, code_t, by_code, first, count, RECOVER_RADIUS)
    return smap, float(np.mean(count > 0))


#: Largest shift (texels, each axis) of Resynthesizer's fill region for a run other than the first.
PEER_SHIFT = 64


def peer_shift(run: int) -> tuple[int, int]:
    """How far run ``run`` of Resynthesizer moves its fill region: (rows, cols) >= 0.

    Resynthesizer takes no seed: its generator starts from a constant inside the
    library, so the same canvas always gives the same tile. Run 0 is the plain
    canvas, (0, 0); every other run draws its shift from a generator seeded with
    the run, each axis in ``[1, PEER_SHIFT]``. A shifted fill region visits its
    pixels in another random order, which is what a seed would change.
    """
    if run == 0:
        return 0, 0
    dy, dx = np.random.default_rng(run).integers(1, PEER_SHIFT + 1, 2)
    return int(dy), int(dx)


def run_resynthesizer(ex8: np.ndarray, size: int, run: int = 0) -> tuple[np.ndarray, float] | str:
    """The Resynthesizer peer on an 8-bit exemplar: (tile, seconds) or why it is unavailable.

    Resynthesizer (``resynthesizer`` on PyPI, a dependency of the ``bench``
    extra) fills the masked pixels of one image from its unmasked ones: the
    canvas holds the exemplar in its top-left corner and, on its right, a fill
    region ``size`` x ``size`` grown by :func:`peer_shift` ``(dy, dx)`` of
    ``run``; the tile is the region's bottom-right ``size`` x ``size`` pixels.
    """
    try:
        from PIL import Image
        from resynthesizer import getDefaultParams, resynthesize
    except ImportError as exc:
        return f"{exc.name} not installed (pip install -e '.[bench]')"
    eh, ew = ex8.shape[:2]
    dy, dx = peer_shift(run)
    h, w = size + dy, ew + dx + size
    canvas = np.zeros((h, w, 3), np.uint8)
    canvas[:eh, :ew] = ex8
    mask = np.full((h, w), 255, np.uint8)
    mask[:eh, :ew] = 0
    params = getDefaultParams()
    params.isMakeSeamlesslyTileableHorizontally = 0
    params.isMakeSeamlesslyTileableVertically = 0
    t0 = time.perf_counter()
    out = resynthesize(Image.fromarray(canvas), Image.fromarray(mask), params)
    seconds = time.perf_counter() - t0
    return np.asarray(out)[dy:, w - size :], seconds


def run_texture_synthesis(
    ex8: np.ndarray, size: int, workdir: Path
) -> tuple[np.ndarray, float] | str:
    """Embark's texture-synthesis CLI: (tile, seconds) or why it is unavailable.

    A Rust program, so no Python extra can declare it: it runs when
    ``texture-synthesis`` is on ``PATH`` (``cargo install --locked texture-synthesis-cli``).
    """
    exe = shutil.which("texture-synthesis")
    if exe is None:
        return "texture-synthesis not on PATH (cargo install --locked texture-synthesis-cli)"
    src, dst = workdir / "ts_exemplar.png", workdir / "ts_out.png"
    write_image(src, ex8.astype(np.float32) / 255.0, SRGB_REC709, "uint8")
    t0 = time.perf_counter()
    proc = subprocess.run(
        [
            exe,
            "--out-size",
            f"{size}x{size}",
            "--seed",
            "0",
            "--out",
            str(dst),
            "generate",
            str(src),
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        return f"texture-synthesis failed: {(proc.stderr.strip().splitlines() or ['?'])[-1]}"
    out = np.round(read_image(dst)[..., :3] * 255.0).astype(np.uint8)
    return out, seconds
