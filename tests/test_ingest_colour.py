"""Ingested values land where OCIO's cg-config puts them in ACEScg.

The expected values are computed here from first principles, not through
OCIO: the sRGB EOTF (IEC 61966-2-1) and the Rec.709 -> AP1 matrix built from
the published primaries and white points with a Bradford chromatic adaptation
(D65 -> the ACES white), which is what the ACES/OCIO configs use.
"""

from __future__ import annotations

import numpy as np
from test_ingest_support import write_capture

from hdt_pipeline import colour, colour_names
from hdt_pipeline.ingest import IngestParams, ingest
from hdt_pipeline.store import open_store, read_conditions

D65 = (0.3127, 0.3290)
ACES_WHITE = (0.32168, 0.33767)
REC709 = [(0.64, 0.33), (0.30, 0.60), (0.15, 0.06)]
AP1 = [(0.713, 0.293), (0.165, 0.830), (0.128, 0.044)]
BRADFORD = np.array(
    [[0.8951, 0.2664, -0.1614], [-0.7502, 1.7135, 0.0367], [0.0389, -0.0685, 1.0296]]
)
#: The Rec.709 -> ACEScg matrix as published (e.g. in the ACES CSC documentation).
PUBLISHED = np.array([[0.6131, 0.3395, 0.0474], [0.0702, 0.9164, 0.0135], [0.0206, 0.1096, 0.8698]])


def _xyz(xy):
    x, y = xy
    return np.array([x / y, 1.0, (1.0 - x - y) / y])


def _rgb_to_xyz(primaries, white):
    p = np.stack([_xyz(c) for c in primaries], axis=1)
    return p * np.linalg.solve(p, _xyz(white))


def rec709_to_ap1() -> np.ndarray:
    src, dst = BRADFORD @ _xyz(D65), BRADFORD @ _xyz(ACES_WHITE)
    cat = np.linalg.inv(BRADFORD) @ np.diag(dst / src) @ BRADFORD
    return np.linalg.inv(_rgb_to_xyz(AP1, ACES_WHITE)) @ cat @ _rgb_to_xyz(REC709, D65)


def srgb_eotf(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def test_matrix_is_the_published_one():
    np.testing.assert_allclose(rec709_to_ap1(), PUBLISHED, atol=6e-5)


def test_srgb_grey_and_linear_rec709_land_on_acescg(tmp_path):
    # sRGB code values: mid-grey (0.5), the encoding of 18 % grey, and a colour
    srgb = np.array([[[0.5, 0.5, 0.5], [0.46135613, 0.46135613, 0.46135613], [0.9, 0.2, 0.04]]])
    linear = np.array([[[0.18, 0.18, 0.18], [1.0, 0.0, 0.0], [0.2, 0.5, 0.8]]])
    m = rec709_to_ap1()
    cap = tmp_path / "cap"
    write_capture(
        cap / "s", [srgb.astype(np.float32)], colorspace=colour_names.SRGB_REC709, dtype="float"
    )
    write_capture(cap / "l", [linear.astype(np.float32)], dtype="float")
    p = IngestParams(dtype="float32")
    got_s = read_conditions(open_store(ingest(cap / "s", tmp_path / "s.hdt", p)["store"]), 0)
    got_l = read_conditions(open_store(ingest(cap / "l", tmp_path / "l.hdt", p)["store"]), 0)
    want_s = srgb_eotf(srgb) @ m.T
    want_l = linear @ m.T
    np.testing.assert_allclose(got_s, want_s, rtol=2e-5, atol=1e-7)
    np.testing.assert_allclose(got_l, want_l, rtol=1e-6, atol=1e-7)
    # landmarks: code 0.5 -> 0.21404 neutral; encoded 18 % grey -> 0.18; neutrals stay neutral
    np.testing.assert_allclose(got_s[0, 0], 0.214041, rtol=2e-5)
    np.testing.assert_allclose(got_s[0, 1], 0.18, rtol=2e-5)
    np.testing.assert_allclose(got_l[0, 0], 0.18, rtol=1e-6)
    np.testing.assert_allclose(got_l[0, 1], PUBLISHED[:, 0], atol=6e-5)


def test_convert_to_half_is_convert_then_cast(rng):
    px = (rng.standard_normal((16, 8, 3)) * 10.0 ** rng.integers(-8, 6, (16, 8, 3))).astype(
        np.float32
    )
    px[0, 0] = [65519.0, 65520.0, -1e6]  # the last finite half, the first rounding to inf
    for src in (colour_names.LINEAR_REC709, colour_names.SRGB_REC709, "ACEScg"):
        got = colour.convert_to_half(px, src, "ACEScg")
        with np.errstate(over="ignore"):
            want = colour.convert(px, src, "ACEScg").astype(np.float16)
        same = (got.view(np.uint16) == want.view(np.uint16)) | (np.isnan(got) & np.isnan(want))
        assert same.all(), src
    rgba = rng.random((4, 4, 4)).astype(np.float32)
    got = colour.convert_to_half(rgba, colour_names.LINEAR_REC709, "ACEScg")
    np.testing.assert_array_equal(got[..., 3], rgba[..., 3].astype(np.float16))


def test_direct_half_path_stores_the_general_paths_values(tmp_path, rng):
    px = [(rng.random((8, 8, 3)) * 3).astype(np.float32) for _ in range(3)]
    src = write_capture(tmp_path / "cap", px, colorspace=colour_names.SRGB_REC709, dtype="float")
    half = open_store(ingest(src, tmp_path / "h.hdt")["store"])  # direct OCIO -> half
    full = open_store(ingest(src, tmp_path / "f.hdt", IngestParams(dtype="float32"))["store"])
    np.testing.assert_array_equal(
        read_conditions(half, range(3)),
        read_conditions(full, range(3)).astype(np.float16).astype(np.float32),
    )
