"""Texture optimization (Kwatra et al. 2005) with self-tuning (Kaspar et al. 2015).

The tile is the minimum of an energy, the sum over output patches of their
distance to the nearest exemplar patch, found by alternating two steps on a
nearest-neighbour field ``nnf`` (patch centres into the exemplar):

* **M-step** (:func:`~._optimize_kernels.search`): every output texel's patch is
  matched against the exemplar by PatchMatch-style propagation from its
  neighbours and random samples; the costs carry Kaspar et al.'s **spatial uniformity** penalty,
  which grows where exemplar texels are used more often than their share, so
  that a few easy patches do not cover the tile (the main cause of visible
  repetition in texture optimization).
* **E-step** (:func:`~._optimize_kernels.vote`): every texel's target is the
  mean of what the patches over it propose, weighted by Kwatra et al.'s robust
  weights (``distance^(r - 2)``, r = 0.8), then **histogram matched** channel by
  channel to the exemplar (Kaspar et al.), which keeps the voting's averaging
  from washing the contrast out.

Matching runs on the analysis features (reduced to :data:`MATCH_DIMS` principal
components) plus Kaspar et al.'s **automatic guidance channel**
(:func:`guidance`): the signed distance to the boundary of the exemplar's large
bright and dark regions, which lets a small patch know where it sits inside a
large structure. The result is the field itself, a source map like every other
method's, so every condition of the BTF stays coherent.

Multi-scale: the field starts at the coarsest level of the feature pyramid
(:func:`~.pixel.pyramid`), each finer level inherits ``2 * parent + child
offset`` and coarse levels iterate more (:func:`iterations_at`). The start is
either seeded from the quilting method (a quilted map of the coarsest level),
which keeps the cells of regular textures, or random, which avoids the lattice
quilting's verbatim continuations leave on stochastic ones (``start``;
``auto`` decides from the exemplar's :func:`regularity`). Everything is
deterministic: the starts use the seeded generator, the kernels are Jacobi
steps with counter-based random samples.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from ..progress import ProgressFn, report
from ._optimize_kernels import remap, search, vote
from .features import principal_components
from .pixel import pyramid, upsample
from .quilt import place_patches
from .remedy import off_centre_autocorrelation

if TYPE_CHECKING:
    from .params import SynthesisParams

#: Principal components of the features the patches are compared on.
MATCH_DIMS = 6
#: Share of the matching energy the guidance channel carries (the features have unit energy).
GUIDE_ENERGY = 0.25
#: Smoothing of the leading feature before its regions are segmented, in exemplar sides.
GUIDE_SIGMA = 1.0 / 32.0
#: Kwatra et al.'s robust exponent r: a patch's vote weighs ``distance^((r - 2) / 2)``.
ROBUST_R = 0.8
#: Random candidates per texel and M-step.
SAMPLES = 4
#: The empty source map :func:`~._optimize_kernels.search` takes when its target is the tile.
NO_MAP = np.zeros((0, 0, 2), np.int32)
#: Quantiles the histogram matching maps through.
QUANTILES = 129
#: Output texels the histogram of a target is estimated from (regular stride).
HISTOGRAM_SAMPLE = 16384
#: Coarse levels run at most this many times ``iterations``.
MAX_ITERATION_FACTOR = 4
#: Regularity (:func:`regularity`) above which ``start = auto`` starts from quilting: chosen on
#: the tuning exemplars (brick 0.77, reptile skin 0.58, text 0.37 keep their cells only
#: from a quilted start; grass 0.10, metal 0.13 and nuts 0.21 repeat on a lattice from it).
REGULAR = 0.3
#: Patch side of the quilted start, as a fraction of the coarsest exemplar side.
START_PATCH = 0.25


def guidance(feats: np.ndarray) -> np.ndarray:
    """Kaspar et al.'s automatic guidance: signed distance to the large regions' borders.

    The leading feature channel is smoothed (Gaussian, :data:`GUIDE_SIGMA` of
    the exemplar side), split at its median into bright and dark regions, and
    each texel gets its distance to the border, positive inside bright ones;
    scaled to carry :data:`GUIDE_ENERGY` of the matching energy.

    Parameters
    ----------
    feats : (H, W, K) float32, normalised features (leading channel first)

    Returns
    -------
    (H, W, 1) float32.
    """
    lead = ndimage.gaussian_filter(
        feats[:, :, 0].astype(np.float64), GUIDE_SIGMA * min(feats.shape[:2]), mode="reflect"
    )
    bright = lead > np.median(lead)
    sdt = ndimage.distance_transform_edt(bright) - ndimage.distance_transform_edt(~bright)
    sdt -= sdt.mean()
    std = float(sdt.std())
    scale = math.sqrt(GUIDE_ENERGY) / std if std > 0 else 0.0
    return (sdt * scale).astype(np.float32)[:, :, None]


def matching_features(feats: np.ndarray) -> np.ndarray:
    """The features patches are compared on: leading components plus guidance, (H, W, D) float32."""
    h, w, k = feats.shape
    lead = principal_components(feats.reshape(h * w, k), MATCH_DIMS).reshape(h, w, -1)
    return np.ascontiguousarray(np.concatenate([lead, guidance(feats)], axis=2), np.float32)


def match_histograms(target: np.ndarray, exemplar: np.ndarray) -> np.ndarray:
    """Map each channel of ``target`` through its quantiles onto the exemplar's.

    Parameters
    ----------
    target : (Ho, Wo, D) float32
    exemplar : (H, W, D) float32

    Returns
    -------
    (Ho, Wo, D) float32 whose per-channel distributions follow the exemplar's
    (quantiles estimated from a regular sample of at most
    :data:`HISTOGRAM_SAMPLE` texels).
    """
    d = target.shape[2]
    t = target.reshape(-1, d)
    e = exemplar.reshape(-1, d)
    qs = np.linspace(0.0, 1.0, QUANTILES)
    t_q = np.quantile(t[:: max(1, t.shape[0] // HISTOGRAM_SAMPLE)], qs, axis=0)
    e_q = np.quantile(e, qs, axis=0)
    xp = np.maximum.accumulate(t_q, axis=0)
    return remap(np.ascontiguousarray(t), xp, e_q).reshape(target.shape)


def _patch_use(centres: np.ndarray, radius: int) -> np.ndarray:
    """Mean, over the patch at each centre, of how many patches use each texel."""
    side = 2 * radius + 1
    used = ndimage.uniform_filter(centres, side, mode="constant") * side**2
    return ndimage.uniform_filter(used, side, mode="constant")


def uniformity_penalty(
    nnf: np.ndarray, exemplar: tuple[int, int], radius: int, weight: float
) -> np.ndarray:
    """Kaspar et al.'s spatial uniformity: a cost per exemplar centre for over-used texels.

    Each output patch uses the ``(2 r + 1)^2`` exemplar texels around its
    centre; the occurrence of a centre is the mean, over its patch, of how many
    patches use each texel, relative to what a uniform use of the valid centres
    would give there (so that texels near the exemplar border, which fewer
    patches can reach, are not taken for under-used). A candidate centre pays
    ``weight`` times the amount by which its occurrence exceeds 1.

    Returns
    -------
    (H, W) float64 >= 0.
    """
    h, w = exemplar
    centres = np.bincount(
        (nnf[..., 0].astype(np.int64) * w + nnf[..., 1]).ravel(), minlength=h * w
    ).reshape(h, w)
    uniform = np.zeros((h, w))
    uniform[radius : h - radius, radius : w - radius] = centres.sum() / max(
        1, (h - 2 * radius) * (w - 2 * radius)
    )
    occurrence = _patch_use(centres.astype(np.float64), radius) / np.maximum(
        _patch_use(uniform, radius), 1e-12
    )
    return weight * np.maximum(occurrence - 1.0, 0.0)


def nearby_use(nnf: np.ndarray, exemplar: tuple[int, int], cell: int, wrap: bool) -> np.ndarray:
    """How many output texels near each cell use each exemplar centre.

    The output is cut into ``cell x cell`` cells; entry ``[gy, gx, cy, cx]`` counts
    the texels of cell (gy, gx) and of its 8 neighbours (across the wrap when
    ``wrap``) whose centre is (cy, cx). Two texels of one cell window using the
    same centre show the same exemplar texel close together: a repeat.

    Returns
    -------
    (Cy, Cx, H, W) float32.
    """
    ho, wo = nnf.shape[:2]
    ny, nx = -(-ho // cell), -(-wo // cell)
    ys, xs = np.indices((ho, wo))
    counts = np.zeros((ny, nx, *exemplar), np.float32)
    np.add.at(counts, (ys // cell, xs // cell, nnf[..., 0], nnf[..., 1]), 1.0)
    mode = "wrap" if wrap else "constant"
    return ndimage.uniform_filter(counts, size=(3, 3, 1, 1), mode=mode) * 9.0


@dataclasses.dataclass(frozen=True)
class Level:
    """One pyramid level: its matching features, patch radius and output size."""

    feats: np.ndarray
    radius: int
    height: int
    width: int


def _levels(feats: np.ndarray, params: SynthesisParams) -> list[Level]:
    out = []
    for lvl, f in enumerate(pyramid(matching_features(feats), params.levels)):
        radius = min(params.patch_radius, (min(f.shape[:2]) - 1) // 2)
        out.append(
            Level(f, radius, math.ceil(params.height / 2**lvl), math.ceil(params.width / 2**lvl))
        )
    return out


def _clamp_centres(nnf: np.ndarray, exemplar: tuple[int, int], radius: int) -> np.ndarray:
    out = nnf.copy()
    out[..., 0] = np.clip(out[..., 0], radius, exemplar[0] - 1 - radius)
    out[..., 1] = np.clip(out[..., 1], radius, exemplar[1] - 1 - radius)
    return out


def quilted_start(level: Level, params: SynthesisParams) -> np.ndarray:
    """The coarsest level's starting field: a quilted map of that level (seeded; plain
    placement unless ``reuse`` is given)."""
    side = min(level.feats.shape[:2])
    patch = max(4, min(side, round(START_PATCH * side)))
    start = dataclasses.replace(
        params,
        width=level.width,
        height=level.height,
        patch=patch,
        overlap=max(1, patch // 3),
        reuse=0.0 if params.reuse is None else params.reuse,
        tileable=params.tileable and min(level.width, level.height) >= patch + patch // 3,
    )
    smap, _ = place_patches(level.feats, start)
    return _clamp_centres(smap, level.feats.shape[:2], level.radius)


def iterations_at(level: int, iterations: int) -> int:
    """Iterations at pyramid level ``level`` (0 = finest): ``iterations`` times 2^level, capped.

    A level has a quarter of the texels of the one below it, so doubling its
    iterations halves its share of the cost; the finest level runs half of
    ``iterations`` (at least 1), as the coarser levels have already settled the
    layout and it only refines the detail.
    """
    if level == 0:
        return max(1, iterations // 2)
    return iterations * min(2**level, MAX_ITERATION_FACTOR)


def regularity(feats: np.ndarray) -> float:
    """How periodic the exemplar is: the highest autocorrelation away from the central peak.

    The normalised autocorrelation of the leading feature channel, lags up to
    half the exemplar, outside its central peak
    (:func:`~.remedy.off_centre_autocorrelation`): near 0 for stochastic
    textures, near 1 for a texture that repeats a cell.
    """
    ac, away = off_centre_autocorrelation(feats)
    return float(ac[away].max()) if away.any() else 0.0


def chosen_start(feats: np.ndarray, params: SynthesisParams) -> str:
    """``params.start``; ``auto``: quilt above :data:`REGULAR` regularity, else random."""
    if params.start != "auto":
        return params.start
    return "quilt" if regularity(feats) > REGULAR else "random"


def random_start(level: Level, params: SynthesisParams) -> np.ndarray:
    """Seeded random centres at the coarsest level: (height, width, 2) int32."""
    rng = np.random.default_rng(params.seed)
    h, w = level.feats.shape[:2]
    r = level.radius
    rows = rng.integers(r, h - r, (level.height, level.width))
    cols = rng.integers(r, w - r, (level.height, level.width))
    return np.stack([rows, cols], axis=-1).astype(np.int32)


def optimize(
    feats: np.ndarray, params: SynthesisParams, progress: ProgressFn | None = None
) -> tuple[np.ndarray, SynthesisParams]:
    """Self-tuning texture optimization: (height, width, 2) int32 source map, and ``params``
    (the start it chose, :func:`chosen_start`, follows from them)."""
    levels = _levels(feats, params)
    top = len(levels) - 1
    nnf = (quilted_start if chosen_start(feats, params) == "quilt" else random_start)(
        levels[top], params
    )
    schedule = [iterations_at(lvl, params.iterations) for lvl in range(len(levels))]
    total, done = sum(schedule), 0
    for lvl in range(top, -1, -1):
        lev = levels[lvl]
        shape = lev.feats.shape[:2]
        if lvl < top:
            nnf = _clamp_centres(upsample(nnf, lev.height, lev.width, shape), shape, lev.radius)
        # two unrelated patches are 2 (2r + 1)^2 apart on average (unit-energy features)
        unrelated = 2.0 * (2 * lev.radius + 1) ** 2 * (1.0 + GUIDE_ENERGY)
        weight = np.ones(nnf.shape[:2])
        for it in range(schedule[lvl]):
            voted = vote(lev.feats, nnf, weight, lev.radius, params.tileable)
            target = match_histograms(voted, lev.feats)
            pen = uniformity_penalty(nnf, shape, lev.radius, params.uniformity * unrelated)
            key = (params.seed * 64 + lvl) * 64 + it
            cell = max(1, min(shape) // 2)
            near = nearby_use(nnf, shape, cell, params.tileable)
            nnf, cost = search(
                target, NO_MAP, lev.feats, nnf, pen, near, cell, params.spread * unrelated,
                lev.radius, params.tileable, key, SAMPLES, np.ones(nnf.shape[:2], np.bool_),
            )  # fmt: skip
            weight = (cost / unrelated + 1e-3) ** ((ROBUST_R - 2.0) / 2.0)
            done += 1
            report(progress, done, total, f"level {lvl}")
    return nnf, params
