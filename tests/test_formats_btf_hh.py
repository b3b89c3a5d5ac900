"""Our ``.btf`` files as the Bonn C++ reader (``btf.hh``, shipped by ``btf-extractor``) reads them.

``load_like_btf_hh`` is a minimal, independent reading that follows ``LoadBTF``'s
steps for a DFMF or FMF file field by field, with the checks that make it return
``nullptr`` (signature bytes, the meta-data size, one light table for every view,
DFMF ``rows == LightCount * LightCount`` and one scalar size for every channel,
FMF ``rows == LightCount * LightCount * ChannelCount`` and FMF header version < 3,
``cols == Width * Height``, nothing after the last plane). FMF keeps one U whose
row ``lv * ChannelCount + c`` is channel ``c`` (``Offsets[c] = c * K * DataSize``,
``UElementStride = ChannelCount * DataSize``) and one S*V for every channel.
``fetch`` is ``BTFFetchSpectrum`` for colour model 0: ``lv = view * LightCount +
light``, ``xy = y * Width + x`` after ``LoadBTF`` flipped the rows to a bottom-up
origin, then ``exp(x) - 1e-5`` when ``DynamicRangeReduction`` is set.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from hdt_pipeline import grids
from hdt_pipeline.capture.render import render_conditions
from hdt_pipeline.formats.ubo2014_reader import BtfReader
from hdt_pipeline.formats.ubo2014_writer import write_btf

#: BTFCommonHeader: Size, Version, 3 x char[80], PPMM, Vector3 RGB.
COMMON_HEADER = struct.Struct("<II80s80s80sf3f")


class NotLoadable(Exception):
    """Where ``LoadBTF`` would return nullptr."""


def load_like_btf_hh(path: Path) -> dict:
    buf = path.read_bytes()
    pos = 0

    def take(fmt: str):
        nonlocal pos
        size = struct.calcsize("<" + fmt)
        if pos + size > len(buf):
            raise NotLoadable(f"read past the end at {pos}")
        out = struct.unpack_from("<" + fmt, buf, pos)
        pos += size
        return out

    tail = {b"DFMF": b"08FC", b"FMF1": b"2FCE", b"FMF0": b"6FC"}.get(buf[1:5])
    if buf[:1] != b"!" or tail is None or buf[5 : 5 + len(tail)] != tail:
        raise NotLoadable("signature")
    layout = buf[1:5].decode()
    pos = 5 + len(tail)
    rotations = buf[pos : pos + 1] == b"R"
    pos += int(rotations)
    start = pos
    size, version, *_, ppmm, _r, _g, _b = take("II80s80s80sf3f")
    out = {"version": version, "ppmm": ppmm, "layout": layout}
    out["cosine"] = take("I")[0] if version > 1 else 0
    if version > 2:
        n = take("I")[0]
        out["xml"] = buf[pos : pos + n].decode()
        pos += n
    channels = 3
    if version > 3:
        channels = take("I")[0]
        names = []
        for _ in range(channels):
            n = take("I")[0]
            names.append(buf[pos : pos + n].decode())
            pos += n
        out["channels"] = names
    if pos - start != size:
        raise NotLoadable("header size")
    n_views = take("I")[0]
    light_count = 0
    views, lights = [], None
    for _ in range(n_views):
        views.append(take("2f"))
        n = take("I")[0]
        if light_count == 0:
            light_count = n
            lights = np.array(take(f"{2 * n}f")).reshape(n, 2)
        elif n == light_count:
            pos += 8 * n
        else:
            raise NotLoadable("light count differs between views")
    width, height = take("II")
    if rotations:
        n_rot = take("I")[0]
        pos += 36 * n_rot
    if layout == "DFMF":
        color_model, data_size, u_planes, sxv_planes, ks = _dfmf_planes(
            take, channels, light_count, width, height
        )
        drr = 0
    else:
        color_model, drr = 0, 0
        if layout == "FMF1":
            header_version = take("B")[0]
            if header_version >= 1:
                drr = take("I")[0]
            if header_version >= 2:
                hw, hh = take("II")
                take(f"{hw * hh}H")
            if header_version >= 3:
                raise NotLoadable("FMF header version")
        k0, data_size, k1 = take("IBI")
        k = max(1, min(k0, k1))
        rows, cols = take("II")
        take(f"{k * data_size}s")  # the singular values, read and dropped
        if rows != light_count * light_count * channels or cols != width * height:
            raise NotLoadable(f"rows {rows} (expected {light_count**2 * channels}) or cols {cols}")
        dtype = {2: "<f2", 4: "<f4", 8: "<f8"}[data_size]
        u = np.frombuffer(bytes(take(f"{rows * k * data_size}s")[0]), dtype).reshape(rows, k)
        sxv = np.frombuffer(bytes(take(f"{cols * k * data_size}s")[0]), dtype)
        sxv = sxv.reshape(height, width, k)[::-1].reshape(cols, k)  # "Flip origin"
        u_planes = [u[c::channels] for c in range(channels)]
        sxv_planes, ks = [sxv] * channels, [k] * channels
    if pos != len(buf):
        raise NotLoadable("bytes after the last plane")
    out.update(
        views=np.array(views),
        lights=lights,
        width=width,
        height=height,
        components=ks,
        color_model=color_model,
        data_size=data_size,
        u=u_planes,
        sxv=sxv_planes,
        light_count=light_count,
        drr=drr,
    )
    return out


def _dfmf_planes(take, channels: int, light_count: int, width: int, height: int):
    """DFMF after the rotations: (colour model, data size, U planes, S*V planes, K per channel)."""
    _num_components, color_model = take("Ii")
    take("3f")
    take("9f")
    rows_expected, cols_expected = light_count * light_count, width * height
    data_size = 0
    u_planes, sxv_planes, ks = [], [], []
    for _ in range(channels):
        scalar = take("B")[0]
        if data_size == 0:
            data_size = scalar
        elif data_size != scalar:
            raise NotLoadable("scalar sizes differ between channels")
        k = take("I")[0]
        rows, cols = take("II")
        if rows != rows_expected or cols != cols_expected:
            raise NotLoadable(f"rows {rows} (expected {rows_expected}) or cols {cols}")
        dtype = {2: "<f2", 4: "<f4", 8: "<f8"}[scalar]
        take(f"{k * scalar}s")  # the singular values, read and dropped
        u = np.frombuffer(bytes(take(f"{rows * k * scalar}s")[0]), dtype).reshape(rows, k)
        sxv = np.frombuffer(bytes(take(f"{cols * k * scalar}s")[0]), dtype)
        u_planes.append(u)
        sxv_planes.append(sxv.reshape(height, width, k)[::-1].reshape(cols, k))  # "Flip origin"
        ks.append(k)
    return color_model, data_size, u_planes, sxv_planes, ks


def fetch(btf: dict, light: int, view: int, x: int, y: int) -> np.ndarray:
    """``BTFFetchSpectrum(btf, light, view, x, y)`` for colour model 0, float32 sums."""
    lv = view * btf["light_count"] + light
    xy = y * btf["width"] + x
    out = np.array(
        [
            np.dot(u[lv].astype(np.float32), s[xy].astype(np.float32))
            for u, s in zip(btf["u"], btf["sxv"], strict=True)
        ]
    )
    return np.exp(out) - np.float32(1e-5) if btf["drr"] else out


def _fetches_match(hh: dict, ours: BtfReader, seed: int) -> None:
    """20 random ``BTFFetchSpectrum`` calls against our reader's conditions."""
    rng = np.random.default_rng(seed)
    for _ in range(20):
        v, li = rng.integers(0, hh["light_count"], 2)
        x, y = rng.integers(0, hh["width"]), rng.integers(0, hh["height"])
        img = ours.read_condition(int(v * hh["light_count"] + li))
        # btf.hh counts y from the bottom row; we count rows from the top
        np.testing.assert_allclose(
            fetch(hh, li, v, x, y), img[hh["height"] - 1 - y, x], rtol=1e-5, atol=1e-6
        )


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    g = grids.grid("coarse")
    texels = render_conditions("towel", g.conditions, 8)[:, 1:7, 2:7]  # 6 x 5: rows != cols
    path = tmp_path_factory.mktemp("hh") / "towel.btf"
    write_btf(path, texels, g.conditions, components=5, xml="<x/>")
    return path


def test_btf_hh_loads_our_file_and_reads_our_values(written):
    hh = load_like_btf_hh(written)
    assert hh["version"] == 4 and hh["cosine"] == 1 and hh["channels"] == ["R", "G", "B"]
    assert hh["color_model"] == 0 and hh["data_size"] == 2 and hh["components"] == [5, 5, 5]
    assert (hh["width"], hh["height"]) == (5, 6) and hh["xml"] == "<x/>"
    with BtfReader(written) as ours:
        # the direction tables are ours, as (inclination, azimuth) radians
        views = ours.conditions[:: ours.header.n_lights, :2]
        lights = ours.conditions[: ours.header.n_lights, 2:]
        for table, stored in ((views, hh["views"]), (lights, hh["lights"])):
            np.testing.assert_allclose(stored[:, 0], table[:, 0], atol=1e-6)
            d = np.angle(np.exp(1j * (stored[:, 1] - table[:, 1])))
            np.testing.assert_allclose(d[table[:, 0] > 0], 0.0, atol=1e-6)
        _fetches_match(hh, ours, seed=0)


def test_btf_hh_needs_as_many_views_as_lights(tmp_path):
    g = grids.grid("coarse-light")  # 1 view x 19 lights: btf.hh expects 19 * 19 rows
    path = tmp_path / "light.btf"
    summary = write_btf(
        path, render_conditions("towel", g.conditions, 8), g.conditions, components=2
    )
    assert summary["btf_hh_loadable"] is False
    with pytest.raises(NotLoadable, match="rows 19"):
        load_like_btf_hh(path)
    with BtfReader(path) as ours:  # our reader takes it
        assert ours.header.n_conditions == 19


def test_btf_hh_loads_a_logluv_file(tmp_path):
    """Colour model 11 changes only the header's model number: ``LoadBTF``'s checks pass."""
    g = grids.grid("coarse")
    path = tmp_path / "leather.btf"
    texels = render_conditions("leather", g.conditions, 8)[:, :6, :5]
    write_btf(path, texels, g.conditions, components=3, color_model="logluv")
    hh = load_like_btf_hh(path)
    assert hh["color_model"] == 11 and hh["data_size"] == 2 and hh["components"] == [3, 3, 3]
    with BtfReader(path) as ours:
        for c in range(3):
            u, sxv = ours.factors(c)
            np.testing.assert_array_equal(hh["u"][c].astype(np.float32), u)
            flipped = sxv.reshape(6, 5, 3)[::-1].reshape(30, 3)  # btf.hh's bottom-up rows
            np.testing.assert_array_equal(hh["sxv"][c].astype(np.float32), flipped)


@pytest.mark.parametrize("dynamic_range", ["log", "linear"])
def test_btf_hh_loads_our_fmf_file_and_reads_our_values(tmp_path, dynamic_range):
    """FMF1 with and without the dynamic-range reduction: ``LoadBTF``'s FMF checks pass,
    ``BTFFetchSpectrum`` (shared S*V, interleaved U, ``exp(x) - 1e-5``) gives our values."""
    g = grids.grid("coarse")
    texels = render_conditions("leather", g.conditions, 8)[:, 1:7, 2:7]
    path = tmp_path / "leather.btf"
    write_btf(path, texels, g.conditions, components=4, layout="fmf", dynamic_range=dynamic_range)
    hh = load_like_btf_hh(path)
    assert hh["layout"] == "FMF1" and hh["drr"] == (dynamic_range == "log")
    assert hh["data_size"] == 2 and hh["components"] == [4, 4, 4] and hh["cosine"] == 1
    with BtfReader(path) as ours:
        for c in range(3):
            u, sxv = ours.factors(c)
            np.testing.assert_array_equal(hh["u"][c].astype(np.float32), u)
            flipped = sxv.reshape(6, 5, 4)[::-1].reshape(30, 4)
            np.testing.assert_array_equal(hh["sxv"][c].astype(np.float32), flipped)
        _fetches_match(hh, ours, seed=1)
