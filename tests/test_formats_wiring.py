"""The Bonn formats end to end from the command line: ``hdt ingest`` of a zip and of a
``.btf``, ``hdt export --format btf``, ``hdt render`` of an asset whose material names
a ``.btf``, RGBA and layered captures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from test_formats_bonn_zip import build_zip
from test_render_support import make_store, quad, write_asset

from hdt_pipeline import colour, grids
from hdt_pipeline.capture import store_from_texels
from hdt_pipeline.capture.render import render_conditions
from hdt_pipeline.cli.main import main
from hdt_pipeline.colour_names import LINEAR_REC709, SRGB_REC709
from hdt_pipeline.formats.bonn_zip import BonnZip
from hdt_pipeline.formats.ubo2014_reader import BtfReader
from hdt_pipeline.images import read_image
from hdt_pipeline.ingest.resample import resample
from hdt_pipeline.store import open_source, open_store, read_conditions

LIN = LINEAR_REC709


def hdt(capsys, *args) -> tuple[int, dict | str]:
    """Run ``hdt --json ARGS``: (exit code, the JSON summary or the stderr text)."""
    code = main([str(args[0]), "--json", *map(str, args[1:])])
    out = capsys.readouterr()
    return code, (json.loads(out.out) if code == 0 else out.err)


def only(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# --------------------------------------------------------------------------- zip archives
@pytest.fixture(scope="module")
def light_only():
    g = grids.grid("ubo81-light")
    return g, np.clip(render_conditions("towel", g.conditions, 8)[:, 1:7, 1:7], 0, 1)


@pytest.mark.parametrize("ext", [".jpg", ".hdr"])
def test_ingest_reads_a_bonn_zip_in_place(tmp_path, capsys, light_only, ext, monkeypatch):
    from hdt_pipeline.formats import bonn_zip

    shm = tmp_path / "shm"  # where members are decoded from (tmpfs by default)
    shm.mkdir()
    monkeypatch.setattr(bonn_zip, "SHM", shm)
    g, px = light_only
    perm = np.random.default_rng(1).permutation(g.n)
    archive = tmp_path / f"wool{ext}.zip"
    build_zip(archive, g.conditions[perm], px[perm], ext)
    before = only(tmp_path)
    code, s = hdt(capsys, "ingest", archive, "--out", tmp_path / "s.hdt", "--working-space", LIN)
    assert code == 0, s
    assert only(tmp_path) == sorted([*before, "s.hdt"])  # nothing unpacked beside the store
    assert only(shm) == []  # each member's RAM file is removed once read
    assert s["grid"] == "ubo81-light" and s["conditions"] == 81 and s["source"]["kind"] == "archive"
    st = open_store(s["store"])
    np.testing.assert_allclose(st.conditions, g.conditions, atol=1e-12)
    space = SRGB_REC709 if ext == ".jpg" else LIN
    assert st.attrs["colorspace"]["input"] == [space]
    with BonnZip(archive) as z:
        for i in (0, 40, 80):
            want = colour.convert(z.read(i), space, LIN)
            np.testing.assert_allclose(read_conditions(st, i), want, rtol=1e-3, atol=1e-4)


def test_zip_ingest_resamples_and_its_digest_follows_the_members(tmp_path, capsys, light_only):
    from hdt_pipeline.ingest import input_digests

    g, px = light_only
    a, b = tmp_path / "a.zip", tmp_path / "b.zip"
    build_zip(a, g.conditions, px, ".hdr")
    px2 = px.copy()
    px2[5] += 0.25
    build_zip(b, g.conditions, px2, ".hdr")
    assert input_digests(a)["images"] != input_digests(b)["images"]
    assert input_digests(a) == input_digests(a)
    code, s = hdt(capsys, "ingest", a, "--out", tmp_path / "s.hdt", "--size", "3")
    assert code == 0, s
    assert s["shape"] == [3, 3, 3]


def test_zip_member_that_is_not_an_image_names_the_member(tmp_path, capsys, light_only):
    g, px = light_only
    archive = tmp_path / "a.zip"
    build_zip(archive, g.conditions[:-1], px[:-1], ".hdr", extra={})
    import zipfile

    from hdt_pipeline.formats.bonn_zip import member_name

    last = member_name(*np.degrees(g.conditions[-1]), ".hdr")
    with zipfile.ZipFile(archive, "a") as zf:
        zf.writestr("wool/" + last, b"#?RADIANCE\nnot really\n")
    code, err = hdt(capsys, "ingest", archive, "--out", tmp_path / "s.hdt")
    assert code == 2
    assert err.count("\n") == 1 and "a.zip" in err and last in err, err
    assert only(tmp_path) == ["a.zip", "enc"]


# --------------------------------------------------------------------------- .btf files
@pytest.fixture(scope="module")
def towel_store(tmp_path_factory):
    """The towel on the 'coarse' grid (a full product, as many views as lights), 8 px."""
    g = grids.grid("coarse")
    d = tmp_path_factory.mktemp("towel")
    return store_from_texels(d / "t.hdt", g.conditions, render_conditions("towel", g.conditions, 8))


def test_export_btf_from_the_command_line_reads_back(tmp_path, capsys, towel_store):
    code, s = hdt(
        capsys,
        "export",
        towel_store,
        "--format",
        "btf",
        "--components",
        "6",
        "--scalar",
        "float",
        "--out",
        tmp_path / "t.btf",
    )
    assert code == 0, s
    assert s["components"] == [6, 6, 6] and s["compression_ratio"] > 1
    st = open_store(towel_store)
    with BtfReader(tmp_path / "t.btf") as btf:
        assert btf.header.signature == "!DFMF08FCR" and btf.header.cosine_flag
        got = btf.read_conditions(np.arange(btf.header.n_conditions))
        # every value is the file's own rank-6 product, to float tolerance
        for c in range(3):
            u, sxv = btf.factors(c)
            want = (u.astype(np.float64) @ sxv.T.astype(np.float64)).reshape(-1, 8, 8)
            np.testing.assert_allclose(got[..., c], want, rtol=1e-5, atol=1e-6)
        # ... and the factorization of the store: the error the summary states
        order = [btf_row for btf_row in _rows_of(st.conditions, btf.conditions)]
        a = read_conditions(st, order).astype(np.float64)
        for c in range(3):
            rel = np.linalg.norm(got[..., c] - a[..., c]) / np.linalg.norm(a[..., c])
            assert rel == pytest.approx(s["rel_error"][c], rel=1e-3, abs=1e-5)
            assert rel < 0.2
        assert st.attrs["colorspace"]["working"] in btf.header.xml


def test_export_btf_dynamic_range_reduction(tmp_path, capsys, towel_store):
    """``--dynamic-range log`` writes FMF1 with the flag set; the stated error is the
    decoded file's against the store."""
    out = tmp_path / "d.btf"
    args = ["--format", "btf", "--components", "5", "--dynamic-range", "log", "--out", out]
    code, s = hdt(capsys, "export", towel_store, *args)
    assert code == 0, s
    assert (s["layout"], s["dynamic_range"], s["components"]) == ("fmf", "log", [5, 5, 5])
    st = open_store(towel_store)
    with BtfReader(out) as btf:
        assert btf.header.signature == "!FMF12FCER" and btf.header.dynamic_range_reduction == 1
        got = btf.read_conditions(np.arange(btf.header.n_conditions)).astype(np.float64)
        a = read_conditions(st, _rows_of(st.conditions, btf.conditions)).astype(np.float64)
        for c in range(3):  # every value is exp(the file's rank-5 product) - 1e-5
            u, sxv = btf.factors(c)
            want = np.exp(u.astype(np.float64) @ sxv.T.astype(np.float64)) - 1e-5
            np.testing.assert_allclose(got[..., c], want.reshape(-1, 8, 8), rtol=1e-5, atol=1e-7)
    for c in range(3):
        rel = np.linalg.norm(got[..., c] - a[..., c]) / np.linalg.norm(a[..., c])
        assert rel == pytest.approx(s["rel_error"][c], rel=1e-3, abs=1e-5)


def _rows_of(store_conditions: np.ndarray, file_conditions: np.ndarray) -> list[int]:
    """Store row of each file row (the file is view-major, the store in grid order)."""
    g = grids.grid_from_conditions(store_conditions)
    return [g.find(*row) for row in file_conditions]


def test_export_btf_max_error_and_bad_options(tmp_path, capsys, towel_store):
    code, s = hdt(
        capsys,
        "export",
        towel_store,
        "--format",
        "btf",
        "--max-error",
        "0.05",
        "--out",
        tmp_path / "e.btf",
    )
    assert code == 0, s
    assert all(e <= 0.05 for e in s["rel_error"])
    for args, flag in [
        (["--format", "btf"], "--components"),
        (["--format", "btf", "--components", "4", "--condition", "0"], "--condition"),
        (["--condition", "0", "--components", "4"], "--components"),
        (["--format", "btf", "--components", "0"], "--components"),
        (
            ["--format", "btf", "--components", "2", "--layout", "dfmf", "--dynamic-range", "log"],
            "--dynamic-range",
        ),
        (
            ["--format", "btf", "--components", "2", "--layout", "fmf", "--color-model", "logluv"],
            "--color-model",
        ),
        (["--condition", "0", "--dynamic-range", "log"], "--dynamic-range"),
        (["--condition", "0", "--power-iterations", "2"], "--power-iterations"),
        (
            ["--format", "btf", "--components", "2", "--power-iterations", "-1"],
            "--power-iterations",
        ),
    ]:
        out = tmp_path / "bad"
        out.mkdir(exist_ok=True)
        code, err = hdt(capsys, "export", towel_store, *args, "--out", out / "x.btf")
        assert code == 2 and flag in err and err.count("\n") == 1, (args, err)
        assert only(out) == []
    code, err = hdt(
        capsys,
        "export",
        towel_store,
        "--format",
        "btf",
        "--components",
        "2",
        "--out",
        tmp_path / "bad" / "x.exr",
    )
    assert code == 2 and "x.exr" in err and only(tmp_path / "bad") == []


def test_ingest_btf_streams_it_into_a_store(tmp_path, capsys, towel_store):
    btf_path = tmp_path / "t.btf"
    code, s = hdt(
        capsys, "export", towel_store, "--format", "btf", "--components", "5", "--out", btf_path
    )
    assert code == 0, s
    code, s = hdt(
        capsys,
        "ingest",
        btf_path,
        "--out",
        tmp_path / "s.hdt",
        "--dtype",
        "float32",
        "--working-space",
        LIN,
    )
    assert code == 0, s
    st = open_store(s["store"])
    working = open_store(towel_store).attrs["colorspace"]["working"]
    # the file names its colour space, which ingest reads as the input's
    assert st.attrs["colorspace"]["input"] == [working]
    assert s["grid"] == "coarse" and s["source"]["kind"] == "btf"
    with BtfReader(btf_path) as btf:
        np.testing.assert_allclose(st.conditions, btf.conditions, atol=1e-12)
        want = btf.read_conditions(np.arange(btf.header.n_conditions))
    # (single-condition decodes sum in another order than the block decode)
    np.testing.assert_allclose(read_conditions(st, np.arange(st.n)), want, rtol=1e-5, atol=1e-7)
    code, s = hdt(
        capsys,
        "ingest",
        btf_path,
        "--out",
        tmp_path / "r.hdt",
        "--size",
        "4",
        "--dtype",
        "float32",
        "--working-space",
        LIN,
    )
    assert code == 0, s
    # resampled once in the factors: the resampled conditions, up to rounding
    small = read_conditions(open_store(s["store"]), [3, 17])
    for j, i in enumerate([3, 17]):
        np.testing.assert_allclose(small[j], resample(want[i], (4, 4)), rtol=1e-5, atol=1e-6)
    assert s["source"]["size"] == [8, 8]
    # a non-linear conversion (the file declared sRGB-encoded) resamples every condition
    code, s = hdt(
        capsys,
        "ingest",
        btf_path,
        "--out",
        tmp_path / "e.hdt",
        "--size",
        "4",
        "--dtype",
        "float32",
        "--colorspace",
        "sRGB Encoded Rec.709 (sRGB)",
        "--working-space",
        LIN,
    )
    assert code == 0, s
    from hdt_pipeline import colour

    enc = colour.convert(want[3], "sRGB Encoded Rec.709 (sRGB)", LIN)
    np.testing.assert_allclose(
        read_conditions(open_store(s["store"]), 3), resample(enc, (4, 4)), rtol=1e-5, atol=1e-6
    )


def test_render_reads_a_btf_directly(tmp_path, capsys):
    """An asset whose material names a .btf renders as the store ingested from it."""
    store = make_store(tmp_path / "m.hdt", "coarse", 16)
    btf_path = tmp_path / "m.btf"
    code, s = hdt(
        capsys,
        "export",
        store,
        "--format",
        "btf",
        "--components",
        "8",
        "--scalar",
        "float",
        "--out",
        btf_path,
    )
    assert code == 0, s
    code, s = hdt(
        capsys,
        "ingest",
        btf_path,
        "--out",
        tmp_path / "b.hdt",
        "--dtype",
        "float32",
        "--working-space",
        LIN,
    )
    assert code == 0, s
    pts, faces, st = quad()
    frames = {}
    for name, source in (("btf", btf_path), ("store", tmp_path / "b.hdt")):
        asset = write_asset(
            tmp_path / f"{name}.usda",
            source,
            pts,
            faces,
            st,
            eye=(0.3, 0.2, 3.0),
            target=(0, 0, 0),
            lights=(("distant", (0.3, 0.4, 0.87), 1.0),),
        )
        code, s = hdt(
            capsys,
            "render",
            asset,
            "--out",
            tmp_path / f"{name}.exr",
            "--width",
            "24",
            "--height",
            "24",
        )
        assert code == 0, s
        assert s["conditions_read"] < s["conditions_total"]
        frames[name] = read_image(tmp_path / f"{name}.exr")
    assert frames["btf"][..., 3].sum() > 200
    np.testing.assert_allclose(frames["btf"], frames["store"], rtol=2e-3, atol=2e-4)
    src = open_source(btf_path)
    assert src.n == open_store(tmp_path / "b.hdt").n and src.shape == (16, 16, 3)


def test_a_btf_has_no_synthesis(tmp_path, capsys, towel_store):
    btf_path = tmp_path / "t.btf"
    assert (
        hdt(
            capsys, "export", towel_store, "--format", "btf", "--components", "2", "--out", btf_path
        )[0]
        == 0
    )
    pts, faces, st = quad()
    asset = write_asset(
        tmp_path / "a.usda",
        btf_path,
        pts,
        faces,
        st,
        eye=(0, 0, 3),
        target=(0, 0, 0),
        synthesis="tile",
    )
    code, err = hdt(capsys, "render", asset, "--out", tmp_path / "r.exr")
    assert code == 2 and "t.btf" in err and "--synthesis none" in err
    assert not (tmp_path / "r.exr").exists()


# --------------------------------------------------------------------------- RGBA, layers
def _write_exr(path: Path, pixels: np.ndarray, names: tuple[str, ...]) -> None:
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, oiio.HALF)
    spec.channelnames = names
    spec.attribute("oiio:ColorSpace", LIN)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(np.ascontiguousarray(pixels))
    out.close()


def _manifest(folder: Path, files: list[str], conditions_deg, **top) -> Path:
    keys = ("theta_view", "phi_view", "theta_light", "phi_light")
    doc = {
        "schema": "hdt.capture/1",
        "colorspace": LIN,
        "images": [
            {"file": f, **dict(zip(keys, c, strict=True))}
            for f, c in zip(files, conditions_deg, strict=True)
        ],
        **top,
    }
    (folder / "capture.json").write_text(json.dumps(doc))
    return folder / "capture.json"


@pytest.fixture
def layered(tmp_path, rng):
    """Two layered EXRs (diffuse.*, specular.*), written by OpenImageIO."""
    cond = [(0, 0, 0, 0), (0, 0, 30, 90)]
    diffuse = (rng.random((2, 6, 5, 3)) * 0.5).astype(np.float16).astype(np.float32)
    specular = (rng.random((2, 6, 5, 3)) + 1).astype(np.float16).astype(np.float32)
    names = ("diffuse.R", "diffuse.G", "diffuse.B", "specular.R", "specular.G", "specular.B")
    files = []
    for i in range(2):
        files.append(f"l{i}.exr")
        _write_exr(tmp_path / files[-1], np.concatenate([diffuse[i], specular[i]], -1), names)
    return tmp_path, files, cond, diffuse, specular


def test_layered_exr_picks_a_layer(layered, capsys):
    folder, files, cond, diffuse, specular = layered
    m = _manifest(folder, files, cond)
    out = folder / "out"
    out.mkdir()
    code, err = hdt(capsys, "ingest", m, "--out", out / "s.hdt")
    assert code == 2 and "diffuse, specular" in err and "--channels" in err, err
    code, err = hdt(capsys, "ingest", m, "--out", out / "s.hdt", "--channels", "glossy")
    assert code == 2 and "no layer 'glossy'" in err and "--channels" in err, err
    assert only(out) == []
    code, s = hdt(
        capsys, "ingest", m, "--out", out / "d.hdt", "--channels", "diffuse", "--working-space", LIN
    )
    assert code == 0, s
    assert s["shape"] == [6, 5, 3] and s["source"]["layer"] == "diffuse"
    np.testing.assert_array_equal(read_conditions(open_store(s["store"]), [0, 1]), diffuse)
    m = _manifest(folder, files, cond, channels="specular")
    code, s = hdt(capsys, "ingest", m, "--out", out / "p.hdt", "--working-space", LIN)
    assert code == 0, s
    np.testing.assert_array_equal(read_conditions(open_store(s["store"]), [0, 1]), specular)


def test_render_accepts_a_store_ingested_from_rgba(tmp_path, capsys):
    g = grids.grid("coarse")
    px = render_conditions("towel", g.conditions, 8)
    folder = tmp_path / "cap"
    folder.mkdir()
    files, cond = [], []
    for i, c in enumerate(np.degrees(g.conditions)):
        files.append(f"c{i}.exr")
        cond.append(tuple(float(a) for a in c))
        rgba = np.concatenate([px[i], np.full((8, 8, 1), 0.5, np.float32)], -1)
        _write_exr(folder / files[-1], rgba, ("R", "G", "B", "A"))
    m = _manifest(folder, files, cond)
    code, s = hdt(capsys, "ingest", m, "--out", tmp_path / "s.hdt", "--working-space", LIN)
    assert code == 0, s
    assert s["shape"] == [8, 8, 3] and "dropped" in s["source"]["alpha"]
    pts, faces, st = quad()
    asset = write_asset(
        tmp_path / "a.usda", tmp_path / "s.hdt", pts, faces, st, eye=(0, 0, 3), target=(0, 0, 0)
    )
    code, s = hdt(
        capsys, "render", asset, "--out", tmp_path / "r.exr", "--width", "16", "--height", "16"
    )
    assert code == 0, s
    assert s["pixels_covered"] > 0


def test_a_pipeline_material_may_be_a_bonn_file(tmp_path, light_only):
    from hdt_pipeline.pipeline.config import listed_images

    g, px = light_only
    build_zip(tmp_path / "a.zip", g.conditions, px, ".hdr")
    assert listed_images(tmp_path / "a.zip") == ()  # the archive's own fingerprint covers it


@pytest.mark.slow
def test_layered_map_and_osl_package_take_a_btf(tmp_path, capsys):
    """``hdt map`` on a USD asset (an override layer) and ``hdt package --target osl`` read a
    ``.btf`` in place: the same bake and atlas as with the store ingested from it."""
    from pxr import Usd, UsdGeom, Vt
    from test_map_layered import CAMERA, zup_cm_scene

    store = make_store(tmp_path / "m.hdt", "coarse", 8)
    btf_path = tmp_path / "m.btf"
    args = ("--format", "btf", "--components", "6", "--scalar", "float", "--out", btf_path)
    assert hdt(capsys, "export", store, *args)[0] == 0
    code, s = hdt(
        capsys, "ingest", btf_path, "--out", tmp_path / "b.hdt", "--dtype", "float32",
        "--working-space", LIN,
    )  # fmt: skip
    assert code == 0, s
    scene = zup_cm_scene(tmp_path / "scene.usda")
    stage = Usd.Stage.Open(str(scene))  # the OSL package's frame needs normals
    for path in ("/World/seatA/mesh", "/World/seatB/mesh"):
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(path))
        n = len(mesh.GetPointsAttr().Get())
        mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.tile([0, 0, 1], (n, 1)).astype("f4")))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    stage.GetRootLayer().Save()
    cam = ",".join(map(str, CAMERA))
    baked, atlas = {}, {}
    for name, source in (("btf", btf_path), ("store", tmp_path / "b.hdt")):
        out = tmp_path / name / "seats.usda"
        out.parent.mkdir()
        code, s = hdt(
            capsys, "map", scene, "--store", source, "--out", out, "--camera-pos", cam,
            "--light-dir", "0,0,1", "--bake-size", "16",
        )  # fmt: skip
        assert code == 0, s
        assert s["layered"] and s["store"] == str(source)
        baked[name] = read_image(s["texture"])
        code, p = hdt(capsys, "package", out, "--target", "osl", "--out", tmp_path / f"{name}-osl")
        assert code == 0, p
        atlas[name] = read_image(tmp_path / f"{name}-osl" / "atlas.exr")
        if name == "btf":
            assert p["store_bytes"] == btf_path.stat().st_size
            held = p["conditions_held"]
    assert baked["btf"].std() > 0.01 and held == p["conditions_held"]
    np.testing.assert_allclose(baked["btf"], baked["store"], rtol=2e-3, atol=2e-4)
    np.testing.assert_allclose(atlas["btf"], atlas["store"], rtol=2e-3, atol=2e-4)
