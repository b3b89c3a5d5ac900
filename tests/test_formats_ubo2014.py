"""UBO2014 ``.btf``: header variants, lazy reads against a plain dot product, the
direction tables against the real UBO2014 table, the writer's round trip and rate,
and bad inputs.

The files are built here byte by byte (``build_btf``), independently of the
package's own layout code, following btflib's ``write_ubo_dfmf.m`` /
``write_meta_data.m`` / ``write_bidir_sampling.m`` and ``btf.hh``.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from hdt_pipeline import atomic, grids
from hdt_pipeline.capture.render import render_conditions
from hdt_pipeline.errors import FormatError, InputError, ParameterError
from hdt_pipeline.formats.ubo2014_reader import BtfReader
from hdt_pipeline.formats.ubo2014_writer import K_LADDER, write_btf, write_fmf_factors

EPS = 1e-5
YUV2RGB = np.array([[1.0, 0.0, 1.13983], [1.0, -0.39465, -0.5806], [1.0, 2.03211, 0.0]])
SCALAR = {2: "<f2", 4: "<f4", 8: "<f8"}


def _dirs(n: int, rng) -> np.ndarray:
    """(n, 2) (inclination, azimuth in (-pi, pi]) radians, the first at the pole."""
    d = np.stack([rng.uniform(0.1, 1.3, n), rng.uniform(-np.pi, np.pi, n)], axis=1)
    d[0] = 0.0
    return d


def build_btf(
    path: Path,
    *,
    layout: str = "DFMF",
    version: int = 4,
    rotations: bool = True,
    views: np.ndarray | None = None,
    lights: np.ndarray | None = None,
    width: int = 5,
    height: int = 4,
    color_model: int = 0,
    scalar_sizes: tuple[int, ...] = (4, 4, 4),
    ks: tuple[int, ...] = (3, 3, 3),
    header_k: int | None = None,
    cosine: bool = True,
    fmf_header_version: int | None = None,
    drr: int = 0,
    height_map: tuple[int, int] = (0, 0),
    fmf_transposed: bool = False,
    scale: float = 0.3,
    seed: int = 0,
) -> dict:
    """Write a .btf file; returns its factors as float64 (after rounding to the file's scalars).

    Returns ``{"u": [per channel (n, K)], "sxv": [per channel (P, K)], "views", "lights",
    "height_map": (h, w)}``; ``height_map`` is (width, height) of the FMF1 height map,
    ``fmf_transposed`` puts the texels in the rows of U (btflib's other FMF orientation).
    """
    rng = np.random.default_rng(seed)
    views = _dirs(3, rng) if views is None else views
    lights = _dirs(4, rng) if lights is None else lights
    n, p, n_ch = views.shape[0] * lights.shape[0], width * height, len(ks)
    out = [
        b"!DFMF08FC"
        if layout == "DFMF"
        else (b"!FMF12FCE" if fmf_header_version is not None else b"!FMF06FC")
    ]
    if rotations:
        out.append(b"R")
    meta = [struct.pack("<I", version)]
    meta += [b"setup".ljust(80, b"\0"), b"sensor".ljust(80, b"\0"), b"lamp".ljust(80, b"\0")]
    meta.append(struct.pack("<4f", 2.5, 1.0, 1.0, 1.0))
    if version > 1:
        meta.append(struct.pack("<I", int(cosine)))
    if version > 2:
        meta.append(struct.pack("<I", 7) + b"<xml/> ")
    if version > 3:
        meta.append(struct.pack("<I", n_ch))
        meta += [struct.pack("<I", 1) + name.encode() for name in "RGBXYZ"[:n_ch]]
    body = b"".join(meta)
    out.append(struct.pack("<I", 4 + len(body)) + body)
    out.append(struct.pack("<I", views.shape[0]))
    for v in views:
        out.append(v.astype("<f4").tobytes() + struct.pack("<I", lights.shape[0]))
        out.append(lights.astype("<f4").tobytes())
    out.append(struct.pack("<II", width, height))
    if rotations:
        out.append(struct.pack("<I", 1) + np.eye(3, dtype="<f4").tobytes())
    us, sxvs = [], []
    hmap_out = np.zeros((0, 0), np.float32)
    if layout == "DFMF":
        out.append(struct.pack("<Ii", max(ks) if header_k is None else header_k, color_model))
        out.append(np.zeros(3, "<f4").tobytes() + np.eye(3, dtype="<f4").tobytes())
        for c, (size, k) in enumerate(zip(scalar_sizes, ks, strict=True)):
            dt = SCALAR[size]
            u = (rng.standard_normal((n, k)) * scale).astype(dt)
            sxv = (rng.standard_normal((p, k)) * scale).astype(dt)
            out.append(struct.pack("<BIII", size, k, n, p))
            out.append(np.ones(k, dt).tobytes() + u.tobytes() + sxv.tobytes())
            us.append(u.astype(np.float64))
            sxvs.append(sxv.astype(np.float64))
            del c
    else:
        if fmf_header_version is not None:
            out.append(struct.pack("<B", fmf_header_version))
            if fmf_header_version >= 1:
                out.append(struct.pack("<I", drr))
            if fmf_header_version >= 2:
                out.append(struct.pack("<II", *height_map))
                hmap = (np.arange(height_map[0] * height_map[1]) / 4).astype("<f2")
                out.append(hmap.tobytes())
                hmap_out = hmap.astype(np.float32).reshape(height_map[1], height_map[0])
        k = ks[0]
        size = scalar_sizes[0]
        dt = SCALAR[size]
        rows, cols = (p * n_ch, n) if fmf_transposed else (n * n_ch, p)
        out.append(struct.pack("<IBI", k if header_k is None else header_k, size, k))
        out.append(struct.pack("<II", rows, cols))
        u = (rng.standard_normal((rows, k)) * scale).astype(dt)
        sxv = (rng.standard_normal((cols, k)) * scale).astype(dt)
        out.append(np.ones(k, dt).tobytes() + u.tobytes() + sxv.tobytes())
        per_channel = [u.astype(np.float64)[c::n_ch] for c in range(n_ch)]
        shared = [sxv.astype(np.float64)] * n_ch
        us, sxvs = (shared, per_channel) if fmf_transposed else (per_channel, shared)
    path.write_bytes(b"".join(out))
    return {"u": us, "sxv": sxvs, "views": views, "lights": lights, "height_map": hmap_out}


def reference(f: dict, r: int, *, color_model=0, drr=0, cosine=True, height=4, width=5):
    """Condition ``r`` decoded the plain way: (H, W, C) float64."""
    raw = np.stack([f["sxv"][c] @ f["u"][c][r] for c in range(len(f["u"]))], axis=-1)
    if color_model == 11:
        out = np.empty_like(raw)
        for i in range(raw.shape[0]):
            y = np.exp(raw[i, 0]) - EPS
            yuv = np.array([y, raw[i, 1] * (y + EPS), raw[i, 2] * (y + EPS)])
            out[i] = YUV2RGB @ yuv
        raw = out
    if drr:
        raw = np.exp(raw) - EPS
    if not cosine:
        n_lights = f["lights"].shape[0]
        raw = raw * np.cos(f["lights"][r % n_lights, 0])
    return raw.reshape(height, width, -1)


VARIANTS = {
    "dfmf-rgb-float": {},
    "dfmf-rgb-half": {"scalar_sizes": (2, 2, 2)},
    "dfmf-mixed-scalars-k": {"scalar_sizes": (2, 4, 8), "ks": (5, 2, 1)},
    "dfmf-logluv": {"color_model": 11, "ks": (4, 2, 2), "scale": 0.2},
    "dfmf-logluv-half": {"color_model": 11, "scalar_sizes": (2, 2, 2), "scale": 0.2},
    "dfmf-no-cosine": {"cosine": False},
    "dfmf-v1-no-rotations": {"version": 1, "rotations": False},
    "dfmf-v2": {"version": 2, "cosine": False},
    "dfmf-v3": {"version": 3},
    "dfmf-one-channel": {"ks": (3,), "scalar_sizes": (4,)},
    "fmf0": {"layout": "FMF"},
    "fmf0-half": {"layout": "FMF", "scalar_sizes": (2,), "rotations": False},
    "fmf1-v0": {"layout": "FMF", "fmf_header_version": 0},
    "fmf1-drr-off": {"layout": "FMF", "fmf_header_version": 1, "drr": 0},
    "fmf1-drr-on": {"layout": "FMF", "fmf_header_version": 1, "drr": 1},
    "fmf1-heightmap": {"layout": "FMF", "fmf_header_version": 2, "drr": 1, "height_map": (3, 2)},
    "fmf1-transposed-drr": {
        "layout": "FMF",
        "fmf_header_version": 1,
        "drr": 1,
        "fmf_transposed": True,
    },
    "fmf0-transposed-half": {"layout": "FMF", "fmf_transposed": True, "scalar_sizes": (2,)},
}


@pytest.fixture(params=sorted(VARIANTS))
def variant(request, tmp_path):
    kw = dict(VARIANTS[request.param])
    path = tmp_path / f"{request.param}.btf"
    factors = build_btf(path, **kw)
    return path, kw, factors


def test_header_fields(variant):
    path, kw, f = variant
    with BtfReader(path) as btf:
        h = btf.header
        assert h.layout == kw.get("layout", "DFMF")
        assert h.version == kw.get("version", 4)
        assert h.signature.endswith("R") == kw.get("rotations", True)
        assert (h.n_views, h.n_lights, h.width, h.height) == (3, 4, 5, 4)
        assert h.n_channels == len(kw.get("ks", (3, 3, 3)))
        assert btf.components == tuple(k for k in kw.get("ks", (3, 3, 3))) or h.layout == "FMF"
        assert h.cosine_flag == (kw.get("cosine", True) and h.version > 1)
        assert h.color_model == kw.get("color_model", 0)
        assert h.dynamic_range_reduction == kw.get("drr", 0)
        assert h.fmf_transposed == kw.get("fmf_transposed", False)
        np.testing.assert_array_equal(h.height_map, f["height_map"])
        assert h.ppmm == 2.5
        assert h.measurement_setup == "setup"
        assert h.xml == ("<xml/> " if h.version > 2 else "")
        np.testing.assert_allclose(h.views, f["views"].astype(np.float32))
        np.testing.assert_allclose(h.lights, f["lights"].astype(np.float32))
        assert btf.conditions.shape == (12, 4)


def test_condition_equals_plain_dot_product(variant):
    path, kw, f = variant
    dec = {
        "color_model": kw.get("color_model", 0),
        "drr": kw.get("drr", 0),
        "cosine": kw.get("cosine", True) and kw.get("version", 4) > 1,
    }
    with BtfReader(path) as btf:
        for r in (0, 5, 11):
            got = btf.read_condition(r)
            assert got.shape == (4, 5, btf.n_channels) and got.dtype == np.float32
            np.testing.assert_allclose(got, reference(f, r, **dec), rtol=2e-5, atol=2e-5)


def test_blocks_equal_single_conditions(variant):
    path, _, _ = variant
    with BtfReader(path) as btf:
        index = [11, 0, 3, 7, 7, 2, 9]  # more than the fused-kernel rows: the BLAS path
        block = btf.read_conditions(index)
        singles = np.stack([btf.read_condition(i) for i in index])
        np.testing.assert_allclose(block, singles, rtol=1e-5, atol=1e-6)
        texels = btf.read_texels(slice(1, 3), slice(2, 5), conditions=index)
        np.testing.assert_allclose(texels, block[:, 1:3, 2:5], rtol=1e-5, atol=1e-6)
        every = btf.read_texels(slice(0, 1), slice(4, 5))
        np.testing.assert_allclose(every, btf.read_conditions(range(12))[:, 0:1, 4:5], atol=1e-6)


def test_conditions_view_major_in_our_convention(tmp_path):
    f = build_btf(tmp_path / "a.btf")
    with BtfReader(tmp_path / "a.btf") as btf:
        assert btf.grid_name == ""
        for r in range(12):
            v, light = divmod(r, 4)
            for (theta, phi), got in (
                (f["views"][v], btf.conditions[r, :2]),
                (f["lights"][light], btf.conditions[r, 2:]),
            ):
                want_phi = 0.0 if theta == 0 else np.mod(phi, 2 * np.pi)
                np.testing.assert_allclose(got, [theta, want_phi], atol=1e-6)
        assert np.all((btf.conditions[:, [1, 3]] >= 0) & (btf.conditions[:, [1, 3]] < 2 * np.pi))


def test_directions_match_the_real_ubo2014_table(tmp_path, test_data):
    """A file with btflib's dome-1 convention reads as our ubo151 grid.

    ``bonn_angles.bin`` holds (azimuth, ELEVATION); a .btf stores (inclination,
    azimuth in (-pi, pi]) (btflib ``sph2cart2`` / ``create_ubo_dome1_sampling``).
    """
    table = np.fromfile(test_data / "sampling/ubo2014/bonn_angles.bin", "<f8").reshape(3, 151)
    azimuth = np.where(table[0] >= np.pi, table[0] - 2 * np.pi, table[0])
    dirs = np.stack([np.pi / 2 - table[1], azimuth], axis=1)
    path = tmp_path / "ubo151.btf"
    build_btf(path, views=dirs, lights=dirs, width=2, height=1, ks=(1, 1, 1))
    with BtfReader(path) as btf:
        assert btf.grid_name == "ubo151"
        np.testing.assert_array_equal(btf.conditions, grids.grid("ubo151").conditions)
        # file row v * 151 + l is (view v, light l) of the table, inclination = 90 deg - elevation
        for r in (0, 1, 151, 9000, 22800):
            v, light = divmod(r, 151)
            for i, j in ((v, 0), (light, 2)):
                theta = np.pi / 2 - table[1, i]
                np.testing.assert_allclose(btf.conditions[r, j], theta, atol=1e-6)
                if theta > 1e-6:
                    np.testing.assert_allclose(
                        btf.conditions[r, j + 1], np.mod(table[0, i], 2 * np.pi), atol=1e-6
                    )


# --------------------------------------------------------------------------- writer
@pytest.fixture(scope="module")
def towel():
    """A procedural capture on the coarse grid (361 conditions, 12 x 12 px)."""
    g = grids.grid("coarse")
    return g.conditions, render_conditions("towel", g.conditions, 12)


def _low_rank(rng, n=40, h=6, w=7, rank=4):
    views = np.array([[0.0, 0.0], [0.5, 1.0], [0.9, 4.0], [0.7, 2.5]])
    lights = np.array(
        [
            [0.0, 0.0],
            [0.3, 0.5],
            [0.6, 3.0],
            [1.0, 5.0],
            [0.4, 6.0],
            [0.8, 1.5],
            [1.1, 0.2],
            [0.2, 2.2],
            [0.5, 4.4],
            [0.9, 5.5],
        ]
    )
    cond = grids.product_grid(views, lights, "t").conditions
    a = np.einsum("nkc,pkc->npc", rng.random((n, rank, 3)), rng.random((h * w, rank, 3)))
    return cond, a.reshape(n, h, w, 3).astype(np.float32)


@pytest.mark.parametrize("scalar,tol", [("float", 2e-5), ("half", 3e-3)])
def test_writer_round_trip(tmp_path, rng, scalar, tol):
    cond, src = _low_rank(rng)
    perm = rng.permutation(src.shape[0])  # source order is not the file's view-major order
    out = write_btf(tmp_path / "x.btf", src[perm], cond[perm], components=4, scalar=scalar)
    assert out["components"] == [4, 4, 4] and max(out["rel_error"]) < 1e-5
    assert out["passes"] == 4  # one power iteration by default
    with BtfReader(tmp_path / "x.btf") as btf:
        assert btf.header.cosine_flag and btf.header.signature == "!DFMF08FCR"
        back = btf.read_conditions(range(btf.header.n_conditions))
        order = [grids.grid_from_conditions(btf.conditions).find(*c) for c in cond[perm]]
        assert sorted(order) == list(range(40))
        np.testing.assert_allclose(back[order], src[perm], rtol=tol, atol=tol * np.abs(src).max())
        np.testing.assert_allclose(btf.read_condition(order[0]), src[perm][0], rtol=tol, atol=tol)


def test_writer_error_matches_file_and_decreases_in_k(tmp_path, towel):
    cond, src = towel
    norm = np.sqrt(np.sum(src.astype(np.float64) ** 2, axis=(0, 1, 2)))
    errors = []
    for k in (1, 2, 4, 8, 16):
        out = write_btf(
            tmp_path / f"k{k}.btf", src, cond, components=k, scalar="float", power_iterations=1
        )
        with BtfReader(tmp_path / f"k{k}.btf") as btf:
            back = btf.read_conditions(range(btf.header.n_conditions))
        measured = np.sqrt(np.sum((back - src.astype(np.float64)) ** 2, axis=(0, 1, 2))) / norm
        np.testing.assert_allclose(out["rel_error"], measured, rtol=1e-3, atol=1e-6)
        errors.append(measured)
    errors = np.array(errors)
    assert np.all(np.diff(errors, axis=0) < 0), errors


def test_writer_default_reaches_the_optimal_rank_k_error(tmp_path, towel):
    """Eckart-Young: no rank-K factorization of a channel beats its truncated SVD. The
    writer's default (one power iteration) reaches it to 1e-4 on the towel at K = 8;
    the plain sketch (none), whose truncation sits at its own rank's edge, is not."""
    cond, src = towel
    a = src.reshape(src.shape[0], -1, src.shape[-1]).astype(np.float64)
    optimal = []
    for c in range(a.shape[-1]):
        s = np.linalg.svd(a[:, :, c], compute_uv=False)
        optimal.append(np.sqrt((s[8:] ** 2).sum() / (s**2).sum()))
    default = write_btf(tmp_path / "d.btf", src, cond, components=8, scalar="float")
    plain = write_btf(
        tmp_path / "p.btf", src, cond, components=8, scalar="float", power_iterations=0
    )
    np.testing.assert_allclose(default["rel_error"], optimal, rtol=1e-4)
    assert min(np.array(plain["rel_error"]) / optimal) > 1.05  # 1.07-1.16 measured


def test_writer_max_error_picks_least_k(tmp_path, towel):
    cond, src = towel
    out = write_btf(tmp_path / "e.btf", src, cond, max_error=0.02, max_components=32)
    assert all(e <= 0.02 for e in out["rel_error"])
    fewer = write_btf(
        tmp_path / "f.btf", src, cond, components=tuple(k - 1 for k in out["components"])
    )
    assert all(
        e > 0.02 for e, k in zip(fewer["rel_error"], out["components"], strict=True) if k > 1
    )
    with BtfReader(tmp_path / "e.btf") as btf:
        assert btf.components == tuple(out["components"])


def test_writer_streams_a_callable_source(tmp_path, towel):
    cond, src = towel
    calls = []

    def read(start, stop):
        calls.append(stop - start)
        return src[start:stop]

    a = write_btf(tmp_path / "a.btf", read, cond, components=3, memory_bytes=40 * 12 * 12 * 3 * 4)
    b = write_btf(tmp_path / "b.btf", src, cond, components=3)
    assert max(calls) <= 40  # never more than the budget's block of conditions
    np.testing.assert_allclose(a["rel_error"], b["rel_error"], rtol=1e-9)
    with BtfReader(tmp_path / "a.btf") as fa, BtfReader(tmp_path / "b.btf") as fb:
        np.testing.assert_allclose(
            fa.read_conditions(range(361)), fb.read_conditions(range(361)), rtol=2e-3, atol=1e-4
        )


def _nothing_left(folder: Path, name: str) -> None:
    assert not (folder / name).exists()
    assert atomic.stale_siblings(folder / name) == []


def test_writer_rejects_a_partial_product(tmp_path, towel):
    cond, src = towel
    with pytest.raises(InputError, match="every view x light pair") as exc:
        write_btf(tmp_path / "p.btf", src[1:], cond[1:], components=2)
    assert exc.value.field == "conditions"
    _nothing_left(tmp_path, "p.btf")


def test_writer_max_error_unreachable(tmp_path, towel):
    cond, src = towel
    with pytest.raises(ParameterError, match="not reached") as exc:
        write_btf(tmp_path / "m.btf", src, cond, max_error=1e-6, max_components=1, oversample=0)
    assert exc.value.field == "max_error"
    _nothing_left(tmp_path, "m.btf")


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"components": 2, "max_error": 0.1}, "exactly one"),
        ({}, "exactly one"),
        ({"components": 0}, "expected >= 1"),
        ({"max_error": 1.5}, "expected in"),
        ({"components": 2, "scalar": "double"}, "expected one of"),
        ({"components": 2, "layout": "dfmf", "dynamic_range": "log"}, "no dynamic-range field"),
        ({"components": 2, "layout": "fmf", "color_model": "logluv"}, "no colour-model field"),
        ({"components": (2, 3, 2), "layout": "fmf"}, "one K for every channel"),
        ({"components": 2, "dynamic_range": "sqrt"}, "expected one of"),
    ],
)
def test_writer_bad_parameters(tmp_path, towel, kw, match):
    cond, src = towel
    with pytest.raises(ParameterError, match=match):
        write_btf(tmp_path / "b.btf", src, cond, **kw)
    _nothing_left(tmp_path, "b.btf")


def test_writer_bad_source_block(tmp_path, towel):
    cond, src = towel

    def read(start, stop):
        return src[start:stop, :, :11] if start > 0 else src[start:stop]

    with pytest.raises(InputError, match="expected") as exc:
        write_btf(tmp_path / "s.btf", read, cond, components=2, memory_bytes=1)
    assert exc.value.file == "source" and exc.value.field == "texels"
    _nothing_left(tmp_path, "s.btf")


# --------------------------------------------------------------------------- FMF writer
def _low_rank_fmf(rng, log: bool, rank=4, h=6, w=7):
    """A source of rank ``rank`` as one (conditions x channels) x texels matrix (FMF's),
    of its values or (``log``) of their log(x + eps)."""
    cond, _ = _low_rank(rng, h=h, w=w)
    a = np.einsum("nck,pk->npc", rng.random((cond.shape[0], 3, rank)), rng.random((h * w, rank)))
    a = np.exp(-a) - EPS if log else a
    return cond, a.reshape(-1, h, w, 3).astype(np.float32)


@pytest.mark.parametrize("dynamic_range", ["linear", "log"])
def test_fmf_writer_round_trip(tmp_path, rng, dynamic_range):
    cond, src = _low_rank_fmf(rng, dynamic_range == "log")
    perm = rng.permutation(src.shape[0])
    out = write_btf(
        tmp_path / "f.btf",
        src[perm],
        cond[perm],
        components=4,
        scalar="float",
        layout="fmf",
        dynamic_range=dynamic_range,
    )
    assert out["layout"] == "fmf" and out["components"] == [4, 4, 4]
    assert max(out["rel_error"]) < 1e-5 and out["passes"] == 5
    with BtfReader(tmp_path / "f.btf") as btf:
        h = btf.header
        assert (h.layout, h.signature, h.cosine_flag) == ("FMF", "!FMF12FCER", True)
        assert h.dynamic_range_reduction == (dynamic_range == "log")
        assert not h.fmf_transposed and h.height_map.shape == (0, 0)
        order = [grids.grid_from_conditions(btf.conditions).find(*c) for c in cond[perm]]
        back = btf.read_conditions(range(h.n_conditions))[order]
        np.testing.assert_allclose(back, src[perm], rtol=1e-4, atol=1e-5)
        # one S*V for every channel, each channel its own rows of U
        (_, sxv0), (_, sxv2) = btf.factors(0), btf.factors(2)
        np.testing.assert_array_equal(sxv0, sxv2)


@pytest.mark.parametrize("scalar", ["half", "float"])
def test_fmf_writer_error_is_the_decoded_files(tmp_path, towel, scalar):
    """``rel_error`` is the file's decoded scene-linear values against the source."""
    cond, src = towel
    a = src.astype(np.float64)
    norm = np.sqrt(np.sum(a**2, axis=(0, 1, 2)))
    for k in (2, 6):
        out = write_btf(
            tmp_path / "d.btf", src, cond, components=k, scalar=scalar, dynamic_range="log"
        )
        assert out["layout"] == "fmf" and out["components"] == [k] * 3
        with BtfReader(tmp_path / "d.btf") as btf:
            back = btf.read_conditions(range(btf.header.n_conditions)).astype(np.float64)
        measured = np.sqrt(np.sum((back - a) ** 2, axis=(0, 1, 2))) / norm
        np.testing.assert_allclose(out["rel_error"], measured, rtol=1e-3, atol=1e-6)
        assert max(measured) < 0.5


def test_fmf_writer_max_error_picks_least_k_of_the_ladder(tmp_path, towel):
    cond, src = towel
    out = write_btf(tmp_path / "e.btf", src, cond, max_error=0.03, dynamic_range="log")
    k = out["components"][0]
    assert max(out["rel_error"]) <= 0.03 and out["components"] == [k] * 3
    lower = max(x for x in K_LADDER if x < k)
    fewer = write_btf(tmp_path / "f.btf", src, cond, components=lower, dynamic_range="log")
    assert max(fewer["rel_error"]) > 0.03


def test_write_fmf_factors_transposed(tmp_path, rng):
    """btflib's other FMF orientation (texels in U), written by our plane writer."""
    views, lights = _dirs(3, rng), _dirs(2, rng)
    n, h, w, k = 6, 3, 4, 2
    s_vals, u, sxv = np.ones(k), rng.standard_normal((h * w * 3, k)), rng.standard_normal((n, k))
    geometry = dict(views=views, lights=lights, height=h, width=w, channel_names=("R", "G", "B"))
    write_fmf_factors(
        tmp_path / "t.btf", (s_vals, u, sxv), transposed=True, scalar="float", **geometry
    )
    with BtfReader(tmp_path / "t.btf") as btf:
        assert btf.header.fmf_transposed and btf.header.dynamic_range_reduction == 0
        want = np.einsum("pck,nk->npc", u.reshape(h * w, 3, k), sxv).reshape(n, h, w, 3)
        np.testing.assert_allclose(btf.read_conditions(range(n)), want, rtol=1e-5, atol=1e-5)
    with pytest.raises(InputError, match="expected") as exc:
        write_fmf_factors(tmp_path / "x.btf", (s_vals, u, sxv), **geometry)
    assert exc.value.field == "factors"
    _nothing_left(tmp_path, "x.btf")


# --------------------------------------------------------------------------- bad inputs
def _fail(path: Path, field: str, match: str) -> None:
    with pytest.raises(FormatError, match=match) as exc:
        BtfReader(path)
    assert exc.value.file == str(path)
    assert exc.value.field == field, str(exc.value)
    assert "\n" not in str(exc.value) and str(path) in str(exc.value)


@pytest.mark.parametrize(
    "cut,field",
    [
        (5, "signature"),
        (12, "meta.size"),
        (100, "meta.image_sensor"),
        (291, "meta.n_channels"),
        (300, "channel_names[1]"),
        (330, "views"),
    ],
)
def test_truncated_header(tmp_path, cut, field):
    path = tmp_path / "t.btf"
    build_btf(path)
    path.write_bytes(path.read_bytes()[:cut])
    _fail(path, field, "truncated" if field != "signature" else "signature")


@pytest.mark.parametrize("layout,field", [("DFMF", "channels[2].SxV"), ("FMF", "planes.SxV")])
def test_truncated_planes(tmp_path, layout, field):
    path = tmp_path / "t.btf"
    build_btf(path, layout=layout)
    path.write_bytes(path.read_bytes()[:-3])
    _fail(path, field, "truncated")


def test_height_map_larger_than_the_file(tmp_path):
    path = tmp_path / "h.btf"
    build_btf(path, layout="FMF", fmf_header_version=2, drr=1, height_map=(3, 2))
    data = path.read_bytes()
    at = data.index(struct.pack("<III", 1, 3, 2)) + 4  # after the dynamic-range flag
    path.write_bytes(data[:at] + struct.pack("<II", 3000, 2000) + data[at + 8 :])
    _fail(path, "fmf.height_map", "truncated")


def test_trailing_bytes(tmp_path):
    path = tmp_path / "t.btf"
    build_btf(path)
    path.write_bytes(path.read_bytes() + b"\0\0")
    _fail(path, "planes", "2 trailing bytes")


@pytest.mark.parametrize(
    "head,match",
    [
        (b"BTF0xxxxxxxxxx", "wrong signature"),
        (b"!DFMF09FCR", "wrong signature"),
        (b"!PVF06FCR", "PVF layout"),
        (b"!BDIF06R2!", "BDI layout"),
    ],
)
def test_wrong_signature(tmp_path, head, match):
    path = tmp_path / "s.btf"
    build_btf(path)
    path.write_bytes(head + path.read_bytes()[10:])
    _fail(path, "signature", match)


def test_empty_and_missing_files(tmp_path):
    (tmp_path / "e.btf").write_bytes(b"")
    _fail(tmp_path / "e.btf", "signature", "empty file")
    with pytest.raises(FormatError, match="not found"):
        BtfReader(tmp_path / "none.btf")


def test_inconsistent_component_counts(tmp_path):
    path = tmp_path / "k.btf"
    build_btf(path, ks=(3, 4, 2), header_k=3)
    _fail(path, "channels[1].components", "inconsistent component counts: channel 1 has 4")
    build_btf(path, layout="FMF", header_k=5)
    _fail(path, "fmf.components", "inconsistent component counts")


def test_unsupported_colour_model_and_scalar(tmp_path):
    path = tmp_path / "c.btf"
    build_btf(path, color_model=3)
    _fail(path, "color_model", "unsupported colour model 3")
    build_btf(path, color_model=11, ks=(2, 2), scalar_sizes=(4, 4))
    _fail(path, "color_model", "needs 3 channels")
    data = bytearray(build_btf(path) and path.read_bytes())
    with BtfReader(path) as btf:
        offset = btf.header.planes[0].s_offset - 13
    data[offset] = 3
    path.write_bytes(bytes(data))
    _fail(path, "channels[0].scalar_size", "scalar size 3")


def test_wrong_counts_and_meta_size(tmp_path):
    path = tmp_path / "w.btf"
    build_btf(path)
    data = bytearray(path.read_bytes())
    with BtfReader(path) as btf:
        rows_at = btf.header.planes[0].s_offset - 8
    bad = bytearray(data)
    bad[rows_at : rows_at + 4] = struct.pack("<I", 13)
    path.write_bytes(bytes(bad))
    _fail(path, "channels[0].rows", "13 rows")
    build_btf(path, layout="FMF")
    fmf = bytearray(path.read_bytes())
    with BtfReader(path) as btf:
        rows_at = btf.header.planes[0].s_offset - 8
    fmf[rows_at : rows_at + 4] = struct.pack("<I", 13)
    path.write_bytes(bytes(fmf))
    _fail(path, "rows", r"13 x 20 factor rows x columns; expected 36 x 20 .* or 60 x 12")
    bad = bytearray(data)
    bad[10:14] = struct.pack("<I", struct.unpack("<I", data[10:14])[0] + 4)
    path.write_bytes(bytes(bad))
    _fail(path, "meta.size", "meta-data size says")


def test_light_count_differs_between_views(tmp_path):
    path = tmp_path / "l.btf"
    build_btf(path)
    data = bytearray(path.read_bytes())
    with BtfReader(path) as btf:
        n_lights = btf.header.n_lights
    start = 10 + struct.unpack("<I", data[10:14])[0]  # after the meta data
    second_view = start + 4 + (8 + 4 + 8 * n_lights) + 8
    data[second_view : second_view + 4] = struct.pack("<I", n_lights + 1)
    path.write_bytes(bytes(data))
    _fail(path, "views[1].n_lights", "the light table must be the same")


def test_resampled_reader_is_the_resampled_conditions(tmp_path):
    from hdt_pipeline.ingest.resample import resample

    build_btf(tmp_path / "a.btf", width=8, height=6, scalar_sizes=(2, 2, 2), ks=(3, 2, 3))
    with BtfReader(tmp_path / "a.btf") as btf:
        small = btf.resampled(3, 4, resample)
        assert (small.height, small.width) == (3, 4) and btf.height == 6
        for r in (0, 5):
            np.testing.assert_allclose(
                small.read_condition(r),
                resample(btf.read_condition(r), (3, 4)),
                rtol=1e-5,
                atol=1e-6,
            )
    build_btf(tmp_path / "y.btf", color_model=11)
    with BtfReader(tmp_path / "y.btf") as btf:
        assert not btf.linear
        with pytest.raises(FormatError, match="colour model 0"):
            btf.resampled(2, 2, resample)


def test_sketch_is_its_per_block_kernels_over_any_blocks():
    """The passes are :func:`range_block` rows stacked and the other kernels summed: any
    block size gives the same factors (float tolerance), and the full-rank sketch is exact."""
    from hdt_pipeline.formats import factorize

    rng = np.random.default_rng(4)
    data = rng.random((23, 5, 4, 3)).astype(np.float32)  # 23 conditions, 20 texels, 3 channels

    def read(a, b):
        return data[a:b]

    sk = [factorize.sketch(read, 23, 20, 3, 8, power_iterations=1, block=b, seed=2) for b in (1, 7)]
    for got in ("s", "norm2"):
        np.testing.assert_allclose(getattr(sk[0], got), getattr(sk[1], got), rtol=1e-10)
    a = np.ascontiguousarray(data.reshape(23, 20, 3).transpose(2, 0, 1))
    y, norm2 = factorize.range_block(a, [np.eye(20)[:, :8]] * 3)
    assert y.shape == (3, 23, 8) and np.allclose(y, a[:, :, :8])
    np.testing.assert_allclose(norm2, (a.astype(np.float64) ** 2).sum(axis=(1, 2)))
    q = [np.linalg.qr(a[c].astype(np.float64))[0] for c in range(3)]  # (23, 20) each
    np.testing.assert_allclose(factorize.projection_block(q, a), factorize.corange_block(q, a)
                               .transpose(0, 2, 1))  # fmt: skip
    full = factorize.sketch(read, 23, 20, 3, 20, block=5)
    back = np.einsum("cnk,ck,ckp->cnp", full.u, full.s, full.vt)
    np.testing.assert_allclose(back, a, atol=1e-5)
