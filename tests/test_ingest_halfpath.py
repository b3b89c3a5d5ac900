"""The half-float fast path of ingest: kernels and their numpy twins against plain loops,
bits against OCIO."""

from __future__ import annotations

import sys

import numpy as np
import OpenImageIO as oiio
import pytest
from test_ingest_support import random_images, write_capture

from hdt_pipeline import colour, colour_names, images
from hdt_pipeline.halfbits import HALF_NATIVE
from hdt_pipeline.ingest import IngestParams, _half_numpy, containers, halfpath, ingest, stage
from hdt_pipeline.ingest import _kernels as k
from hdt_pipeline.ingest.halfpath import NUMPY_OPS, half_ops, half_to_half, is_identity, rgb_matrix
from hdt_pipeline.ingest.stream import one_oiio_thread
from hdt_pipeline.store import open_store, read_conditions

LINEAR, SRGB, CFG = (
    colour_names.LINEAR_REC709,
    colour_names.SRGB_REC709,
    colour_names.DEFAULT_CONFIG,
)
#: the kernels need the CPU's half conversions; elsewhere ingest takes their numpy twins
needs_half = pytest.mark.skipif(not HALF_NATIVE, reason="no hardware half conversion")
#: both implementations of the fast path, the kernels only where the CPU runs them
OPS = [
    pytest.param(k, id="kernels", marks=needs_half),
    pytest.param(_half_numpy, id="numpy"),
]


def _halves(rng, n: int) -> np.ndarray:
    """(n, 3) float16 of every magnitude and sign, with subnormals, zeros, -0 and the max."""
    v = rng.standard_normal((n, 3)) * 10.0 ** rng.integers(-8, 5, (n, 3))
    v[:6] = [[0.0, -0.0, 6e-8], [65504.0, -65504.0, 1.0], [6.1e-5, -3e-6, 0.5]] * 2
    with np.errstate(over="ignore"):
        h = v.astype(np.float16)
    h[~np.isfinite(h)] = 1.0
    return h


def reference_matrix_to_half(src: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Plain loop: float32 ``((m0 r + m1 g) + m2 b) + m3`` per channel, cast to half bits."""
    f = src.view(np.float16).astype(np.float32).reshape(-1, 3)
    out = np.empty(f.shape, np.float16)
    with np.errstate(over="ignore"):
        for p in range(f.shape[0]):
            r, g, b = f[p]
            for c in range(3):
                v = ((m[c, 0] * r + m[c, 1] * g) + m[c, 2] * b) + m[c, 3]
                out[p, c] = np.float16(np.float32(v))
    return out.reshape(-1).view(np.uint16)


def reference_any_nonfinite(bits: np.ndarray) -> bool:
    return any(int(b) & 0x7C00 == 0x7C00 for b in bits)


@pytest.mark.parametrize("ops", OPS)
def test_matrix_pass_matches_the_loop(rng, ops):
    src = _halves(rng, 300).reshape(-1).view(np.uint16)
    m = rng.uniform(-2, 2, (3, 4)).astype(np.float32)
    m[:, 3] = [0.0, 0.5, -0.25]
    dst = np.empty_like(src)
    ops.rgb_matrix_to_half(src, m, dst)
    np.testing.assert_array_equal(dst, reference_matrix_to_half(src, m))


@pytest.mark.parametrize("ops", [k, _half_numpy], ids=["kernels", "numpy"])
def test_nonfinite_check_matches_the_loop(rng, ops):
    specials = np.array([np.inf, -np.inf, np.nan, 65504.0, -65504.0, 0.0], np.float16)
    for v in specials:
        for at in (0, 7, 99):
            bits = _halves(rng, 100).reshape(-1)[:100].view(np.uint16).copy()
            bits[at] = v.view(np.uint16)
            assert ops.any_nonfinite(bits) == reference_any_nonfinite(bits)
    assert not ops.any_nonfinite(np.array([0x7BFF, 0xFBFF, 0x8000, 0x03FF], np.uint16))
    assert ops.any_nonfinite(np.array([0x7C00], np.uint16))
    assert ops.any_nonfinite(np.array([0xFFFF], np.uint16))


@pytest.mark.parametrize("ops", OPS)
def test_matrix_pass_overflows_to_inf(ops):
    big = np.full(6, 40000.0, np.float16).view(np.uint16)
    dst = np.empty_like(big)
    ops.rgb_matrix_to_half(big, np.eye(3, 4, dtype=np.float32) * 2, dst)
    assert (dst == 0x7C00).all()  # 80000 rounds to inf
    assert ops.any_nonfinite(dst)


@needs_half
def test_kernels_and_numpy_give_the_same_bits_on_a_large_image(rng):
    src = _halves(rng, 128 * 128).reshape(-1).view(np.uint16)
    m = rng.uniform(-2, 2, (3, 4)).astype(np.float32)
    m[:, 3] = 0.0  # the matrices the fast path takes: -0 stays +0 only through + 0.0
    a, b = np.empty_like(src), np.empty_like(src)
    k.rgb_matrix_to_half(src, m, a)
    _half_numpy.rgb_matrix_to_half(src, m, b)
    np.testing.assert_array_equal(a, b)


def test_the_kernels_are_taken_from_the_threshold_and_only_with_hardware_halves(monkeypatch):
    assert halfpath.wants_kernels(halfpath.KERNEL_VALUES - 1)  # numba is loaded here
    monkeypatch.delitem(sys.modules, "numba")  # as in a process that has not loaded it
    assert not halfpath.wants_kernels(halfpath.KERNEL_VALUES - 1)
    assert halfpath.wants_kernels(halfpath.KERNEL_VALUES)
    monkeypatch.undo()  # numba back in sys.modules before half_ops imports from it
    assert half_ops(False) is NUMPY_OPS
    kernels = half_ops(True)
    assert (kernels.any_nonfinite is k.any_nonfinite) == HALF_NATIVE
    assert (kernels is NUMPY_OPS) != HALF_NATIVE


@pytest.mark.parametrize("kernels", [pytest.param(True, marks=needs_half), False])
@pytest.mark.parametrize("src", [LINEAR, "ACES2065-1"])
def test_matrix_path_has_ocios_bits(rng, src, kernels):
    ops = half_ops(kernels)
    assert rgb_matrix(CFG, src, "ACEScg", ops) is not None
    px = np.clip(_halves(rng, 4096), -30000, 30000).reshape(64, 64, 3)  # no overflow
    out = np.empty_like(px)
    assert half_to_half(px, CFG, src, "ACEScg", out, ops)
    want = colour.convert(px.astype(np.float32), src, "ACEScg").astype(np.float16)
    np.testing.assert_array_equal(out.view(np.uint16), want.view(np.uint16))


def test_no_fast_path_for_curves_alpha_or_bad_values(rng):
    px = _halves(rng, 64).reshape(8, 8, 3)
    out = np.empty_like(px)
    assert rgb_matrix(CFG, SRGB, "ACEScg") is None  # the sRGB curve is not a matrix
    assert not half_to_half(px, CFG, SRGB, "ACEScg", out)
    rgba = np.ones((4, 4, 4), np.float16)
    assert not half_to_half(rgba, CFG, LINEAR, "ACEScg", np.empty_like(rgba))
    px[2, 3, 1] = np.nan
    assert not half_to_half(px, CFG, LINEAR, "ACEScg", out)
    assert not half_to_half(px, CFG, "ACEScg", "ACEScg", out)
    hot = np.zeros((2, 2, 3), np.float16)
    hot[0, 0, 0] = 60000.0  # x 1.45 from ACES2065-1 to ACEScg: beyond the half range
    assert not half_to_half(hot, CFG, "ACES2065-1", "ACEScg", np.empty_like(hot))


def test_same_space_keeps_every_bit(rng):
    assert is_identity(CFG, "ACEScg", "ACEScg") and not is_identity(CFG, LINEAR, "ACEScg")
    px = _halves(rng, 16).reshape(4, 4, 3)
    out = np.empty_like(px)
    assert half_to_half(px, CFG, "ACEScg", "ACEScg", out)
    np.testing.assert_array_equal(out.view(np.uint16), px.view(np.uint16))


@pytest.mark.parametrize("kernels", [pytest.param(True, marks=needs_half), False])
def test_fast_path_stores_the_general_paths_values(tmp_path, rng, monkeypatch, kernels):
    """By the kernels and by numpy, the same bits."""
    monkeypatch.setattr(stage, "wants_kernels", lambda values: kernels)
    taken = []
    real_ops = stage.half_ops
    monkeypatch.setattr(
        stage, "half_ops", lambda kernels: taken.append(kernels) or real_ops(kernels)
    )
    px = random_images(rng, 4, hi=5.0)
    px[1][0, 0] = [-0.0, 1e-7, 65000.0]
    src = write_capture(tmp_path / "cap", px)  # half EXR, Linear Rec.709
    fast = open_store(ingest(src, tmp_path / "h.hdt")["store"])
    assert set(taken) == {kernels}
    full = open_store(ingest(src, tmp_path / "f.hdt", IngestParams(dtype="float32"))["store"])
    np.testing.assert_array_equal(
        read_conditions(fast, range(4)).astype(np.float16).view(np.uint16),
        read_conditions(full, range(4)).astype(np.float16).view(np.uint16),
    )


def test_read_image_keeps_half_only_for_half_files(tmp_path, rng):
    px = random_images(rng, 1)[0]
    images.write_image(tmp_path / "h.exr", px, LINEAR, "half")
    images.write_image(tmp_path / "f.exr", px, LINEAR, "float")
    half = images.read_image(tmp_path / "h.exr", keep_half=True)
    assert half.dtype == np.float16
    np.testing.assert_array_equal(half.astype(np.float32), images.read_image(tmp_path / "h.exr"))
    assert images.read_image(tmp_path / "f.exr", keep_half=True).dtype == np.float32


def test_one_oiio_thread_restores_the_attribute_after_the_last_block():
    before = oiio.get_int_attribute("threads")
    with pytest.raises(RuntimeError), one_oiio_thread():
        assert oiio.get_int_attribute("threads") == 1
        with one_oiio_thread():
            assert oiio.get_int_attribute("threads") == 1
        assert oiio.get_int_attribute("threads") == 1  # the outer block still holds it
        raise RuntimeError
    assert oiio.get_int_attribute("threads") == before


def test_ingest_decodes_on_one_oiio_thread_and_restores_it(tmp_path, rng, monkeypatch):
    src = write_capture(tmp_path / "cap", random_images(rng, 3))
    before = oiio.get_int_attribute("threads")
    seen = []
    real_read = containers.read_image  # every source's pixels are read through Images

    def read(path, keep_half):
        seen.append(oiio.get_int_attribute("threads"))
        return real_read(path, keep_half=keep_half)

    monkeypatch.setattr(containers, "read_image", read)
    ingest(src, tmp_path / "s.hdt")
    assert seen == [1, 1, 1]
    assert oiio.get_int_attribute("threads") == before


@needs_half
@pytest.mark.parametrize("working", ["ACEScg", LINEAR])  # a matrix, and the same space
def test_half_exr_ingest_never_decodes_to_float32(tmp_path, rng, monkeypatch, working):
    """The fast path is the one taken for half EXR: no float32 decode, no OCIO call."""
    src = write_capture(tmp_path / "cap", random_images(rng, 3))

    def refuse(*args, **kwargs):
        raise AssertionError("general path taken")

    monkeypatch.setattr(stage, "convert", refuse)
    monkeypatch.setattr(stage, "convert_to_half", refuse)
    real_read = containers.read_image
    monkeypatch.setattr(
        containers, "read_image", lambda path, keep_half: real_read(path, keep_half=True)
    )
    params = IngestParams(working_space=working)
    assert ingest(src, tmp_path / "s.hdt", params)["conditions"] == 3
