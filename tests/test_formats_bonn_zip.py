"""UBO2003 / ATRIUM zip archives: listing against the grid, in-memory decoding, bad archives."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from hdt_pipeline import grids, images
from hdt_pipeline.capture.render import render_conditions
from hdt_pipeline.colour_names import LINEAR_REC709, SRGB_REC709
from hdt_pipeline.errors import FormatError, ImageError
from hdt_pipeline.formats.bonn_zip import BonnZip, list_archive, member_name


def _encode(tmp: Path, pixels: np.ndarray, ext: str) -> bytes:
    """The bytes of an image file (written through the toolkit's image writer)."""
    path = tmp / f"img{ext}"
    images.write_image(
        path,
        pixels,
        SRGB_REC709 if ext == ".jpg" else LINEAR_REC709,
        "uint8" if ext == ".jpg" else "float",
    )
    return path.read_bytes()


def build_zip(
    path: Path,
    conditions: np.ndarray,
    pixels: np.ndarray,
    ext: str,
    folder: str = "wool/",
    extra: dict[str, bytes] | None = None,
) -> list[bytes]:
    """A Bonn archive: one member per condition (radians), named in integer degrees."""
    tmp = path.parent / "enc"
    tmp.mkdir(exist_ok=True)
    blobs = []
    with zipfile.ZipFile(path, "w") as zf:
        if folder:
            zf.writestr(folder, b"")
        zf.writestr(folder + "readme.txt", b"UBO2003 test archive")
        for c, px in zip(np.degrees(conditions), pixels, strict=True):
            blob = _encode(tmp, px, ext)
            blobs.append(blob)
            zf.writestr(folder + member_name(*c, ext), blob)
        for name, data in (extra or {}).items():
            zf.writestr(name, data)
    return blobs


@pytest.fixture(scope="module")
def light_only(tmp_path_factory):
    """ubo81-light: 81 conditions (view at the normal), 6 x 6 px procedural towel."""
    g = grids.grid("ubo81-light")
    return g, render_conditions("towel", g.conditions, 8)[:, 1:7, 1:7]


@pytest.mark.parametrize("ext,space", [(".jpg", SRGB_REC709), (".hdr", LINEAR_REC709)])
def test_archive_lists_and_decodes_in_memory(tmp_path, light_only, ext, space):
    g, px = light_only
    perm = np.random.default_rng(3).permutation(g.n)  # members in any order
    path = tmp_path / f"a{ext}.zip"
    blobs = build_zip(path, g.conditions[perm], np.clip(px[perm], 0, 1), ext)
    listing = list_archive(path)
    assert listing.grid_name == "ubo81-light" and listing.colorspace == space
    np.testing.assert_array_equal(listing.conditions, g.conditions)
    assert listing.ignored == ("wool/", "wool/readme.txt")
    with BonnZip(path) as z:
        for i in range(g.n):  # JPEG: Pillow from memory gives OIIO's very values, every member
            got = z.read(i)
            j = int(np.flatnonzero(perm == i)[0])
            assert got.shape == (6, 6, 3) and got.dtype == np.float32
            (tmp_path / f"ref{ext}").write_bytes(blobs[j])
            np.testing.assert_array_equal(got, images.read_image(tmp_path / f"ref{ext}"))
            assert z.listing.members[i].endswith(member_name(*np.degrees(g.conditions[i]), ext))
    # the decoded pixels are the capture (JPEG: within its 8-bit lossy coding)
    with BonnZip(path) as z:
        tol = 0.08 if ext == ".jpg" else 0.01
        np.testing.assert_allclose(z.read(5), np.clip(px[5], 0, 1), atol=tol)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [path.name, "enc", f"ref{ext}"]
    )  # nothing unpacked beside the archive


def test_full_ubo81_product_and_a_free_product(tmp_path):
    g = grids.grid("ubo81")
    path = tmp_path / "full.zip"
    one = np.zeros((2, 2, 3), np.float32)
    with zipfile.ZipFile(path, "w") as zf:
        blob = _encode(tmp_path, one, ".hdr")
        for c in np.degrees(g.conditions):
            zf.writestr(member_name(*c, ".hdr").replace(" ", "_"), blob)
    listing = list_archive(path)
    assert listing.grid_name == "ubo81" and listing.n == 6561
    np.testing.assert_array_equal(listing.conditions, g.conditions)
    # directions on no named grid: the product of those present
    views = np.radians([[0, 0], [33, 10], [33, 130]])
    lights = np.radians([[0, 0], [17, 200]])
    free = grids.product_grid(views, lights, "t")
    build_zip(tmp_path / "free.zip", free.conditions, np.zeros((6, 2, 2, 3), np.float32), ".hdr")
    listing = list_archive(tmp_path / "free.zip")
    assert listing.grid_name == "product" and listing.n == 6
    np.testing.assert_allclose(listing.conditions, free.conditions)


def _fail(path: Path, field: str, match: str) -> None:
    with pytest.raises(FormatError, match=match) as exc:
        list_archive(path)
    assert exc.value.file == str(path) and exc.value.field == field, str(exc.value)
    assert "\n" not in str(exc.value)


def test_missing_condition(tmp_path, light_only):
    g, px = light_only
    build_zip(tmp_path / "m.zip", g.conditions[1:], px[1:], ".hdr")
    _fail(
        tmp_path / "m.zip",
        "conditions",
        "1 of the 81 conditions of grid ubo81-light missing, e.g. 'tl000 pl000 tv000 pv000.hdr'",
    )


def test_duplicate_condition(tmp_path, light_only):
    g, px = light_only
    dup = {"other/tl015 pl060 tv000 pv000.hdr": _encode(tmp_path, px[0], ".hdr")}
    build_zip(tmp_path / "d.zip", g.conditions, px, ".hdr", extra=dup)
    _fail(tmp_path / "d.zip", "other/tl015 pl060 tv000 pv000.hdr", "duplicate condition: also in")


@pytest.mark.parametrize(
    "name,match",
    [
        ("wool/tl15 pl060 tv000 pv000.jpg", "does not match"),
        ("wool/tl015 pl060 tv000.jpg", "does not match"),
        ("wool/tl095 pl060 tv000 pv000.jpg", "off the hemisphere"),
        ("wool/tl015 pl360 tv000 pv000.jpg", "off the hemisphere"),
    ],
)
def test_malformed_names(tmp_path, name, match):
    g = grids.grid("coarse-light")
    build_zip(
        tmp_path / "n.zip", g.conditions, np.zeros((g.n, 2, 2, 3)), ".jpg", extra={name: b"x"}
    )
    _fail(tmp_path / "n.zip", name, match)


def test_mixed_encodings(tmp_path):
    g = grids.grid("coarse-light")
    build_zip(
        tmp_path / "x.zip",
        g.conditions,
        np.zeros((g.n, 2, 2, 3)),
        ".jpg",
        extra={"b/tl030 pl000 tv000 pv000.hdr": b"x"},
    )
    _fail(tmp_path / "x.zip", "b/tl030 pl000 tv000 pv000.hdr", "mixes .jpg and .hdr")


def test_truncated_and_non_zip(tmp_path, light_only):
    g, px = light_only
    path = tmp_path / "t.zip"
    build_zip(path, g.conditions, px, ".hdr")
    path.write_bytes(path.read_bytes()[:-100])
    _fail(path, "zip", "not a zip archive or truncated")
    (tmp_path / "junk.zip").write_bytes(b"PK\x03\x04 not really")
    _fail(tmp_path / "junk.zip", "zip", "not a zip archive")
    with pytest.raises(FormatError, match="archive not found"):
        list_archive(tmp_path / "none.zip")
    (tmp_path / "empty.zip").write_bytes(
        zipfile.ZipFile(tmp_path / "e2.zip", "w").close() or (tmp_path / "e2.zip").read_bytes()
    )
    _fail(tmp_path / "empty.zip", "zip", "no images named")


def test_corrupt_member(tmp_path):
    g = grids.grid("coarse-light")
    path = tmp_path / "c.zip"
    build_zip(path, g.conditions, np.full((g.n, 2, 2, 3), 0.5), ".hdr", folder="")
    with BonnZip(path) as z:
        name = z.listing.members[3]
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo(name)
    at = info.header_offset + 30 + len(name.encode()) + 20  # inside the stored pixels
    data[at] ^= 0xFF
    path.write_bytes(bytes(data))
    with BonnZip(path) as z, pytest.raises(FormatError, match="cannot read member") as exc:
        z.read(3)
    assert exc.value.field == name and exc.value.file == str(path)
    garbage = tmp_path / "g.zip"
    build_zip(
        garbage,
        g.conditions[1:],
        np.zeros((g.n - 1, 2, 2, 3)),
        ".hdr",
        folder="",
        extra={"tl000 pl000 tv000 pv000.hdr": b"#?RADIANCE\nnot an image"},
    )
    with BonnZip(garbage) as z, pytest.raises(ImageError) as exc:
        z.read(0)
    assert exc.value.file == str(garbage) and exc.value.field == "tl000 pl000 tv000 pv000.hdr"


def _oiio_jpeg(path: Path, pixels: np.ndarray, orientation: int = 1) -> bytes:
    """An 8-bit JPEG written by OpenImageIO (grey when ``pixels`` has one channel)."""
    import OpenImageIO as oiio

    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, "uint8")
    spec.attribute("Orientation", orientation)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    assert out.write_image(np.round(pixels * 255).astype(np.uint8))
    out.close()
    return path.read_bytes()


def test_grey_and_rotated_jpeg_members(tmp_path):
    """A grey JPEG member decodes in memory as OIIO decodes the file (one channel); a rotated
    one (EXIF orientation 6) is refused naming the archive and the member."""
    from hdt_pipeline.formats.bonn_zip import decode_member

    grey = np.random.default_rng(5).random((5, 7, 1))
    blob = _oiio_jpeg(tmp_path / "g.jpg", grey)
    got = decode_member(blob, "a.zip", "tl000 pl000 tv000 pv000.jpg")
    assert got.shape == (5, 7, 1) and got.dtype == np.float32
    np.testing.assert_array_equal(got, images.read_image(tmp_path / "g.jpg"))
    rotated = _oiio_jpeg(tmp_path / "r.jpg", np.random.default_rng(6).random((4, 4, 3)), 6)
    with pytest.raises(ImageError, match="EXIF orientation 6") as exc:
        decode_member(rotated, "a.zip", "tl000 pl000 tv000 pv000.jpg")
    assert exc.value.file == "a.zip" and exc.value.field == "tl000 pl000 tv000 pv000.jpg"
    with pytest.raises(ImageError, match="truncated or corrupt") as exc:
        decode_member(blob[: len(blob) // 2], "a.zip", "x.jpg")
    assert exc.value.field == "x.jpg"
