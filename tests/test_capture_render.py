"""The procedural materials and the oracle ``render_conditions``."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest

from hdt_pipeline.capture import MATERIALS, _kernels, render_conditions
from hdt_pipeline.capture.materials import TowelParams, WeaveParams
from hdt_pipeline.capture.render import (
    batch_conditions,
    batches,
    iter_render,
    prepare,
    shadow_maps,
    view_maps,
)
from hdt_pipeline.errors import ParameterError
from hdt_pipeline.grids import grid

SIZE = 48


def deg(*rows):
    return np.radians(np.asarray(rows, dtype=np.float64))


def luminance(img):
    return img @ np.array([0.2126, 0.7152, 0.0722], np.float32)


@pytest.mark.parametrize("material", list(MATERIALS))
def test_values_finite_non_negative_and_half_safe(material):
    cond = deg([0, 0, 0, 0], [70, 30, 70, 210], [60, 0, 60, 180], [10, 90, 85, 270], [80, 45, 5, 0])
    img = render_conditions(material, cond, SIZE)
    assert img.shape == (5, SIZE, SIZE, 3) and img.dtype == np.float32
    assert np.isfinite(img).all()
    assert img.min() >= 0.0
    assert img.max() < 65504.0
    # a diffuse material lit from the normal reads about albedo / pi, below 1 / pi
    assert 0.02 < img[0].mean() < 1.0 / np.pi


def test_deterministic_for_a_seed_and_seeds_differ():
    cond = deg([30, 40, 45, 200], [0, 0, 60, 90])
    a = render_conditions("towel", cond, SIZE, seed=3)
    b = render_conditions("towel", cond, SIZE, seed=3)
    c = render_conditions("towel", cond, SIZE, seed=4)
    assert a.tobytes() == b.tobytes()
    assert np.abs(a - c).mean() > 0.05 * a.mean()


def test_same_bytes_at_one_and_two_threads():
    code = (
        "import hashlib, numpy as np\n"
        "from hdt_pipeline.capture import render_conditions\n"
        "c = np.radians([[0, 0, 0, 0], [50, 80, 70, 260], [70, 300, 30, 10]])\n"
        "print(hashlib.sha256(render_conditions('weave', c, 40, seed=1).tobytes()).hexdigest())\n"
    )
    digests = set()
    for threads in ("1", "2"):
        env = {**os.environ, "NUMBA_NUM_THREADS": threads}
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
        )
        digests.add(out.stdout.strip())
    c = np.radians([[0, 0, 0, 0], [50, 80, 70, 260], [70, 300, 30, 10]])
    digests.add(hashlib.sha256(render_conditions("weave", c, 40, seed=1).tobytes()).hexdigest())
    assert len(digests) == 1


@pytest.mark.parametrize("material", ["towel", "weave"])
def test_grazing_light_casts_shadows(material):
    prep = prepare(material, SIZE)
    sh = shadow_maps(prep, deg([0, 0], [45, 0], [75, 0], [75, 225]))
    assert sh[0].min() == 1.0  # light at the normal: nothing is shadowed
    shadowed = (sh < 0.5).mean(axis=(1, 2))
    assert shadowed[2] > 0.1 and shadowed[3] > 0.1
    assert shadowed[2] > 2 * shadowed[1]
    # and it shows in the images: more dark texels, more local contrast
    img = luminance(render_conditions(material, deg([0, 0, 0, 0], [0, 0, 75, 0]), SIZE))
    ratio = img / img.mean(axis=(1, 2), keepdims=True)
    dark = (ratio < 0.4).mean(axis=(1, 2))
    assert dark[1] > dark[0] + 0.05
    assert ratio[1].std() > 1.5 * ratio[0].std()


def test_light_direction_follows_the_convention():
    """Light from +u brightens facets whose normal leans towards +u (phi = 0)."""
    prep = prepare("towel", SIZE)
    img = luminance(render_conditions("towel", deg([0, 0, 50, 0], [0, 0, 50, 180]), SIZE))
    diff = img[0] - img[1]
    assert np.abs(diff).mean() > 0.1 * img.mean()
    assert np.corrcoef(diff.ravel(), prep.normal[..., 0].ravel())[0, 1] > 0.5
    # phi = 90 is the v axis, which points up the image (towards row 0)
    img = luminance(render_conditions("towel", deg([0, 0, 50, 90], [0, 0, 50, 270]), SIZE))
    assert np.corrcoef((img[0] - img[1]).ravel(), prep.normal[..., 1].ravel())[0, 1] > 0.5


def test_parallax_and_masking_change_with_view():
    prep = prepare("towel", SIZE)
    hit, _, _ = view_maps(prep, deg([0, 0], [60, 0], [75, 180]))
    cols = np.mgrid[0:SIZE, 0:SIZE][1]
    shift = (hit[..., 0] - cols + SIZE / 2) % SIZE - SIZE / 2
    assert np.abs(shift[0]).max() < 1e-5
    # seen from +u, points above the mean plane appear displaced towards +u
    seen_height = [_kernels.sample(prep.height, x, y) for x, y in hit[1].reshape(-1, 2)]
    # the shift is (height - z_ref) * tan(theta_view), up to the linear refinement of the hit
    np.testing.assert_allclose(
        shift[1].ravel(), (np.array(seen_height) - prep.z_ref) * np.tan(np.radians(60)), atol=0.02
    )
    assert np.abs(shift[1]).max() > 0.3  # pixels, with a relief of 0.6 px at 48 px
    # masking: at a grazing view part of the relief is hidden behind the rest
    seen = [np.unique(np.floor(h.reshape(-1, 2)).astype(int), axis=0).shape[0] for h in hit]
    assert seen[0] == SIZE * SIZE
    assert seen[2] < 0.9 * SIZE * SIZE
    img = render_conditions("towel", deg([60, 0, 0, 0], [60, 180, 0, 0]), SIZE)
    assert np.abs(img[0] - img[1]).mean() > 0.05 * img.mean()


def test_oracle_is_smooth_in_the_angles():
    base = np.array([40.0, 100.0, 35.0, 200.0])
    near = [base + d for d in ([0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 0.5, 0], [0, 0, 0, 0.5])]
    img = render_conditions("weave", deg(base, *near), SIZE)
    far = render_conditions("weave", deg(base + np.array([0, 0, 20, 60])), SIZE)[0]
    step = [np.abs(img[k] - img[0]).mean() for k in range(1, 5)]
    assert max(step) < 0.02 * img[0].mean()
    assert np.abs(far - img[0]).mean() > 10 * max(step)


def test_images_tile_without_seams():
    img = luminance(render_conditions("towel", deg([30, 70, 40, 300]), 64))[0]
    inner = np.abs(np.diff(img, axis=1)).mean()
    seam = np.abs(img[:, 0] - img[:, -1]).mean()
    assert seam < 1.5 * inner
    inner_v = np.abs(np.diff(img, axis=0)).mean()
    assert np.abs(img[0] - img[-1]).mean() < 1.5 * inner_v


def test_off_grid_conditions_in_any_order():
    cond = deg([12.3, 45.6, 78.9, 301.2], [0, 0, 0, 0], [12.3, 45.6, 5.0, 0.0])
    all_at_once = render_conditions("leather", cond, 32)
    one_by_one = np.concatenate([render_conditions("leather", c[None], 32) for c in cond])
    assert all_at_once.tobytes() == one_by_one.tobytes()


@pytest.mark.parametrize(
    "conditions",
    [np.zeros((3, 3)), np.zeros((0, 4)), deg([90, 0, 0, 0]), deg([0, 0, -1, 0]), [[np.nan] * 4]],
)
def test_bad_conditions_are_parameter_errors(conditions):
    with pytest.raises(ParameterError):
        render_conditions("towel", conditions, 16)


def test_bad_material_size_and_params():
    with pytest.raises(ParameterError, match="towel"):
        render_conditions("velvet", deg([0, 0, 0, 0]), 16)
    for size in (4, 2000, 16.5):
        with pytest.raises(ParameterError, match="size"):
            render_conditions("towel", deg([0, 0, 0, 0]), size)
    with pytest.raises(ParameterError, match="loops"):
        TowelParams(loops=2)
    with pytest.raises(ParameterError, match="relief"):
        TowelParams(relief=0.5)
    with pytest.raises(ParameterError, match="warp"):
        WeaveParams(warp=(0.1, 0.2))


def test_materials_differ_and_weave_threads_differ_in_colour():
    cond = deg([0, 0, 0, 0])
    imgs = {m: render_conditions(m, cond, SIZE)[0] for m in MATERIALS}
    means = {m: img.reshape(-1, 3).mean(axis=0) for m, img in imgs.items()}
    assert len({tuple(np.round(v, 3)) for v in means.values()}) == len(MATERIALS)
    surf = WeaveParams().surface(SIZE, np.random.default_rng(0))
    blue_ratio = surf.albedo[..., 2] / surf.albedo.sum(axis=-1)
    assert blue_ratio.std() > 0.03  # warp and weft dyes are distinct


@pytest.mark.parametrize("name, size", [("paper127", 128), ("ubo151", 64), ("coarse-light", 32)])
def test_batches_cover_every_condition_once_and_hold_whole_views(name, size):
    g = grid(name)
    parts = batches(g, size)
    flat = np.concatenate(parts)
    assert np.array_equal(np.sort(flat), np.arange(g.n))
    step = batch_conditions(size)
    assert max(p.size for p in parts) <= step
    views = [set(g.view_index[p].tolist()) for p in parts]
    assert sum(len(v) for v in views) == g.views.shape[0]  # no view split across batches


def test_iter_render_matches_the_oracle():
    g = grid("coarse-light")
    got = np.empty((g.n, 16, 16, 3), np.float32)
    for index, images in iter_render("weave", g, 16):
        got[index] = images
    pick = [0, 5, 18]
    assert got[pick].tobytes() == render_conditions("weave", g.conditions[pick], 16).tobytes()
