"""Write the bad-input corpus: tiny broken files, ``cases.json`` and ``README.md``.

Run ``python tests/data/bad/make_corpus.py [FOLDER]`` (default: this folder) to
regenerate it; ``tests/test_reliability_bad_inputs.py`` checks that the files
checked in are exactly what this script writes, then runs every case.

A case is a command line (``hdt`` arguments) with placeholders filled in by the
test: ``{bad}`` this corpus (a copy of it), ``{store}`` a valid small store,
``{out}`` an empty folder that must still be empty afterwards. It must exit 2
with one line on stderr, ``error: ...`` naming ``file`` and containing
``expect``; nothing may be left on disk.
"""

from __future__ import annotations

import io
import json
import struct
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

HERE = Path(__file__).resolve().parent
LINEAR = "Linear Rec.709 (sRGB)"

#: name -> {args: hdt arguments, file: the file the message must name, expect: a substring
#: it must contain, why: what is wrong, known_bug (optional): why the toolkit fails it today}
CASES: dict[str, dict] = {}


def case(name: str, args: list[str], file: str, expect: str, why: str, known_bug: str = "") -> None:
    assert name not in CASES, name
    CASES[name] = {"args": args, "file": file, "expect": expect, "why": why}
    if known_bug:
        CASES[name]["known_bug"] = known_bug


# --------------------------------------------------------------------------- writers
def exr_bytes(pixels: np.ndarray, dtype: str = "half") -> bytes:
    """An uncompressed scanline EXR of ``pixels`` (H, W, C) float32, as bytes."""
    h, w, c = pixels.shape
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "x.exr")
        spec = oiio.ImageSpec(w, h, c, oiio.HALF if dtype == "half" else oiio.FLOAT)
        spec.attribute("compression", "none")
        spec.attribute("oiio:ColorSpace", LINEAR)
        spec.attribute("DateTime", "2000:01:01 00:00:00")  # no time stamp: same bytes each run
        out = oiio.ImageOutput.create(path)
        assert out is not None and out.open(path, spec), oiio.geterror()
        assert out.write_image(np.ascontiguousarray(pixels, dtype=np.float32))
        out.close()
        return Path(path).read_bytes()


def hdr_bytes(pixels: np.ndarray) -> bytes:
    """A Radiance HDR file of ``pixels`` (H, W, 3) float32, as bytes."""
    h, w, c = pixels.shape
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "x.hdr")
        out = oiio.ImageOutput.create(path)
        assert out is not None and out.open(path, oiio.ImageSpec(w, h, c, oiio.FLOAT))
        assert out.write_image(np.ascontiguousarray(pixels, dtype=np.float32))
        out.close()
        return Path(path).read_bytes()


def zip_bytes(members: dict[str, bytes]) -> bytes:
    """A zip archive of ``members`` with fixed time stamps (the same bytes each run)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0)), data)
    return buf.getvalue()


def bonn_member(tv: int, pv: int, tl: int, pl: int, sep: str = " ") -> str:
    return sep.join([f"tl{tl:03}", f"pl{pl:03}", f"tv{tv:03}", f"pv{pv:03}"]) + ".hdr"


def btf_bytes(k_header: int = 1, k_channel: int = 1) -> bytes:
    """A tiny DFMF ``.btf``: 1 view, 2 lights, 2 x 2 texels, 3 channels of float factors.

    Written from the layout btflib's ``write_ubo_dfmf.m`` defines, independently of
    the package's writer; ``k_channel > k_header`` makes the counts inconsistent.
    """
    meta = struct.pack("<I", 4) + b"".join(t.ljust(80, b"\0") for t in (b"bad", b"", b""))
    meta += struct.pack("<4f", 1, 1, 1, 1) + struct.pack("<II", 1, 0) + struct.pack("<I", 3)
    meta += b"".join(struct.pack("<I", 1) + n for n in (b"R", b"G", b"B"))
    head = b"!DFMF08FCR" + struct.pack("<I", 4 + len(meta)) + meta
    head += struct.pack("<I", 1) + struct.pack("<2f", 0, 0)  # one view at the normal
    head += struct.pack("<I", 2) + struct.pack("<4f", 0, 0, 0.5, 1.0)  # two lights
    head += struct.pack("<III", 2, 2, 0)  # width, height, no rotations
    head += struct.pack("<Ii", k_header, 0)  # components, colour model 0
    head += struct.pack("<12f", 0, 0, 0, *np.eye(3).ravel())  # colour mean and transform
    body = b""
    for c in range(3):
        body += struct.pack("<BIII", 4, k_channel, 2, 4)
        body += np.full(k_channel * (1 + 2 + 4), 0.25 + c, "<f4").tobytes()
    return head + body


def grey(h: int, w: int, c: int = 3, value: float = 0.5) -> np.ndarray:
    return np.full((h, w, c), value, np.float32)


def manifest(images: list[dict], **top) -> dict:
    doc = {"schema": "hdt.capture/1", "colorspace": LINEAR, "images": images}
    doc.update(top)
    return doc


def entry(file: str, tv=0.0, pv=0.0, tl=0.0, pl=0.0, **extra) -> dict:
    return {
        "file": file,
        "theta_view": tv,
        "phi_view": pv,
        "theta_light": tl,
        "phi_light": pl,
        **extra,
    }


def json_text(doc: dict) -> bytes:
    return (json.dumps(doc, indent=1) + "\n").encode()


USDA_HEAD = '#usda 1.0\n(\n    defaultPrim = "Asset"\n    upAxis = "Y"\n)\n\n'

QUAD_MESH = """    def Scope "geo"
    {
        def Mesh "mesh"
        {
            int[] faceVertexCounts = [3, 3]
            int[] faceVertexIndices = [0, 1, 2, 0, 2, 3]
            point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
            texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
                interpolation = "vertex"
            )
        }
    }
"""


def camera_scene(focal: float) -> str:
    return (
        USDA_HEAD.replace('defaultPrim = "Asset"', 'defaultPrim = "World"')
        + 'def Xform "World"\n{\n    def Camera "cam"\n    {\n'
        + f"        float focalLength = {focal}\n"
        + "        float verticalAperture = 20\n"
        + "        double3 xformOp:translate = (0, 0, 3)\n"
        + '        uniform token[] xformOpOrder = ["xformOp:translate"]\n'
        + "    }\n}\n"
    )


# --------------------------------------------------------------------------- the corpus
def files() -> dict[str, bytes]:
    """Every corpus file: relative name -> bytes."""
    out: dict[str, bytes] = {}
    good = "good_4px.exr"
    out[good] = exr_bytes(grey(4, 4))

    # ---- capture manifests (hdt ingest)
    ok = manifest([entry(good)])
    out["manifest_truncated.json"] = json_text(ok)[:40]
    out["manifest_not_utf8.json"] = b"\xff\xfe\x00\x01binary\x80\x81\x00"
    out["manifest_wrong_type.json"] = json_text(manifest([entry(good, tv="ten")]))
    no_cs = manifest([entry(good)])
    del no_cs["colorspace"]
    out["manifest_missing_colorspace.json"] = json_text(no_cs)
    missing_angle = manifest([entry(good)])
    del missing_angle["images"][0]["phi_light"]
    out["manifest_missing_angle.json"] = json_text(missing_angle)
    out["manifest_no_images.json"] = json_text(manifest([]))
    out["manifest_wrong_schema.json"] = json_text({**ok, "schema": "hdt.capture/9"})
    out["manifest_theta_90.json"] = json_text(manifest([entry(good, tl=95.0)]))
    out["manifest_duplicate.json"] = json_text(
        manifest([entry(good, tl=30.0, pl=20.0), entry(good, tl=30.0, pl=380.0)])
    )
    out["manifest_unknown_colorspace.json"] = json_text(
        manifest([entry(good)], colorspace="Linear Rec.2021 (Imaginary)")
    )
    out["manifest_missing_image.json"] = json_text(manifest([entry("nowhere.exr")]))
    out["manifest_zero_exposure.json"] = json_text(manifest([entry(good, exposure=0)]))
    out["manifest_images_not_a_list.json"] = json_text(manifest({"file": good}))  # type: ignore[arg-type]

    # ---- images (through manifests)
    nan = grey(4, 4)
    nan[2, 1, 0] = np.nan
    out["image_nan.exr"] = exr_bytes(nan)
    out["image_truncated.exr"] = out[good][: len(out[good]) // 2]
    out["image_text.png"] = b"this is not a PNG file\n"
    out["image_8px.exr"] = exr_bytes(grey(8, 8))
    out["image_5_channels.exr"] = exr_bytes(grey(4, 4, 5))
    over = grey(4, 4)
    over[0, 3, 1] = 70000.0
    out["image_over_half.exr"] = exr_bytes(over, "float")
    out["images_nan.json"] = json_text(manifest([entry("image_nan.exr")]))
    out["images_truncated.json"] = json_text(manifest([entry("image_truncated.exr")]))
    out["images_text.json"] = json_text(manifest([entry("image_text.png")]))
    out["images_size_mismatch.json"] = json_text(
        manifest([entry(good), entry("image_8px.exr", tl=30.0)])
    )
    out["images_5_channels.json"] = json_text(manifest([entry("image_5_channels.exr")]))
    out["images_over_half.json"] = json_text(
        manifest([entry("image_over_half.exr")], colorspace="ACEScg")
    )

    # ---- Bonn archives and .btf files (hdt ingest ARCHIVE.zip / FILE.btf)
    # a 2 x 2 product of directions off every named grid (theta 11 and 23 degrees)
    px = hdr_bytes(grey(2, 2))
    product = [(tv, pv, tl, pl) for tv, pv in ((0, 0), (23, 45)) for tl, pl in ((11, 0), (11, 90))]
    good_zip = zip_bytes({"cap/" + bonn_member(*c): px for c in product})
    out["zip_truncated.zip"] = good_zip[: len(good_zip) // 2]
    out["zip_not_a_zip.zip"] = b"PK\x03\x04 this is not really a zip archive\n"
    out["zip_missing_condition.zip"] = zip_bytes(
        {"cap/" + bonn_member(*c): px for c in product[:-1]}
    )
    out["zip_duplicate_condition.zip"] = zip_bytes(
        {
            **{"cap/" + bonn_member(*c): px for c in product},
            "cap/" + bonn_member(*product[1], sep="_"): px,
        }
    )
    good_btf = btf_bytes()
    out["btf_wrong_signature.btf"] = b"!PNG08FCR" + good_btf[9:]
    out["btf_truncated.btf"] = good_btf[: len(good_btf) - 20]
    out["btf_component_counts.btf"] = btf_bytes(k_header=1, k_channel=2)
    # ---- meshes (hdt map)
    out["mesh_good.obj"] = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
    out["mesh_good.obj"] += b"f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n"
    out["mesh_empty.obj"] = b""
    out["mesh_no_faces.obj"] = b"v 0 0 0\nv 1 0 0\nv 1 1 0\n"
    out["mesh_zero_area.obj"] = b"v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n"
    # OBJ and PLY readers drop NaN vertices with their faces: USD keeps them
    out["mesh_nan_vertex.usda"] = (
        b'#usda 1.0\n\ndef Mesh "mesh"\n{\n    int[] faceVertexCounts = [3]\n'
        b"    int[] faceVertexIndices = [0, 1, 2]\n"
        b"    point3f[] points = [(0, 0, 0), (nan, 0, 0), (1, 1, 0)]\n}\n"
    )
    out["mesh_bad_index.obj"] = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 9\n"
    ply_head = (
        b"ply\nformat binary_little_endian 1.0\nelement vertex 8\n"
        b"property float x\nproperty float y\nproperty float z\n"
        b"element face 12\nproperty list uchar int vertex_indices\nend_header\n"
    )
    out["mesh_truncated.ply"] = ply_head + np.zeros(5, "<f4").tobytes()
    out["mesh_unknown_format.fbx"] = b"Kaydara FBX Binary  \x00\x1a\x00"

    # ---- USD scenes and assets (hdt map --scene, hdt render)
    out["scene_truncated.usda"] = camera_scene(35.0).encode()[:60]
    out["scene_focal_zero.usda"] = camera_scene(0.0).encode()
    out["asset_garbage.usdc"] = b"PXR-USDC\x00\x00\x00\x00garbage"
    out["asset_no_camera.usda"] = (
        USDA_HEAD + 'def Xform "Asset"\n{\n' + QUAD_MESH + "}\n"
    ).encode()
    out["asset_no_mesh.usda"] = (USDA_HEAD + 'def Xform "Asset"\n{\n}\n').encode()

    # ---- pipeline files (hdt run)
    towel = '[materials.towel.capture]\nmaterial = "towel"\ngrid = "coarse"\nsize = 16\n\n'
    scene = '[scene]\nmesh = "mesh_good.obj"\nmaterial = "towel"\n'
    head = 'schema = "hdt.pipeline/1"\nworkdir = "pipeline_out"\n\n'
    out["pipeline_bad_toml.toml"] = (head + "[scene\nmesh = mesh_good.obj\n").encode()
    out["pipeline_unknown_material.toml"] = (
        head + towel + scene.replace('material = "towel"', 'material = "velvet"')
    ).encode()
    out["pipeline_no_scene.toml"] = (head + towel).encode()
    out["pipeline_wrong_type.toml"] = (
        head + towel + scene + "\n[render]\nwidth = 'big'\n"
    ).encode()
    out["pipeline_missing_mesh.toml"] = (
        head + towel + scene.replace("mesh_good.obj", "nowhere.obj")
    ).encode()
    out["pipeline_unknown_capture_material.toml"] = (
        head + towel.replace('material = "towel"', 'material = "velvet"') + scene
    ).encode()
    out["pipeline_not_utf8.toml"] = b'schema = "\xff\xfe"\n'
    return out


#: command -> (arguments after the input file, rows: input, the file the message must
#: name (None: the input), a substring it must contain, what is wrong)
# fmt: off
FAMILIES: dict[str, tuple[list[str], list[tuple]]] = {
    "ingest": (["--out", "{out}/s.hdt"], [
        ("manifest_truncated.json", None, "not valid JSON", "JSON cut off mid-document"),
        ("manifest_not_utf8.json", None, "not valid JSON", "binary bytes, not UTF-8"),
        ("manifest_wrong_type.json", None, "images/0/theta_view", "an angle given as a string"),
        ("manifest_missing_colorspace.json", None, "'colorspace' is a required", "no colorspace"),
        ("manifest_missing_angle.json", None, "'phi_light' is a required", "no phi_light"),
        ("manifest_no_images.json", None, "lists no images", "empty image list"),
        ("manifest_wrong_schema.json", None, "'hdt.capture/1' was expected", "schema version 9"),
        ("manifest_theta_90.json", None, "theta must be in [0, 90)", "light below the horizon"),
        ("manifest_duplicate.json", None, "duplicate condition", "phi 20 = phi 380"),
        ("manifest_unknown_colorspace.json", None, "Linear Rec.2021", "not in the config"),
        ("manifest_missing_image.json", None, "file not found", "a listed image does not exist"),
        ("manifest_zero_exposure.json", None, "images/0/exposure", "exposure must be > 0"),
        ("manifest_images_not_a_list.json", None, "not of type 'array'", "images is an object"),
        ("images_nan.json", "image_nan.exr", "NaN/Inf", "one NaN pixel"),
        ("images_truncated.json", "image_truncated.exr", "cannot read image", "EXR cut in half"),
        ("images_text.json", "image_text.png", "cannot read image", "a text file named .png"),
        ("images_size_mismatch.json", "image_8px.exr", "differs", "8x8 beside 4x4"),
        ("images_5_channels.json", "image_5_channels.exr", "1 to 4 channels", "5 channels"),
        ("images_over_half.json", "image_over_half.exr", "float16", "70000 > half max"),
        ("zip_truncated.zip", None, "zip: not a zip archive or truncated", "zip cut in half"),
        ("zip_not_a_zip.zip", None, "zip: not a zip archive", "a zip signature, then text"),
        ("zip_missing_condition.zip", None, "conditions: 1 of the 4 conditions",
         "a 2 x 2 product without one condition"),
        ("zip_duplicate_condition.zip", None, "duplicate condition",
         "one condition named with spaces and with underscores"),
        ("btf_wrong_signature.btf", None, "signature: wrong signature", "!PNG, not !DFMF"),
        ("btf_truncated.btf", None, "truncated", "the last plane cut short"),
        ("btf_component_counts.btf", None, "inconsistent component counts",
         "a channel with more components than the header's maximum"),
    ]),
    "map": (["--store", "{store}", "--out", "{out}/a.usda"], [
        ("mesh_empty.obj", None, "empty", "zero bytes"),
        ("mesh_no_faces.obj", None, "no faces", "vertices only"),
        ("mesh_zero_area.obj", None, "degenerate", "every face has zero area"),
        ("mesh_nan_vertex.usda", None, "non-finite", "a NaN coordinate"),
        ("mesh_bad_index.obj", None, "no faces", "its only face names vertex 9 of 3"),
        ("mesh_truncated.ply", None, "cannot read mesh", "binary PLY cut short"),
        ("mesh_unknown_format.fbx", None, "unsupported mesh format", "not a format we read"),
    ]),
    "render": (["--out", "{out}/r.exr", "--width", "8", "--height", "8"], [
        ("asset_garbage.usdc", None, "cannot open USD asset", "crate header then garbage"),
        ("asset_no_camera.usda", None, "no camera", "render needs the asset's camera"),
        ("asset_no_mesh.usda", None, "no mesh", "an asset without /Asset/geo/mesh"),
    ]),
    "run": ([], [
        ("pipeline_bad_toml.toml", None, "not valid TOML", "unclosed table header"),
        ("pipeline_not_utf8.toml", None, "not valid TOML", "bytes that are not UTF-8"),
        ("pipeline_unknown_material.toml", None, "'velvet' is not defined", "no such material"),
        ("pipeline_no_scene.toml", None, "'scene' is a required", "required [scene] absent"),
        ("pipeline_wrong_type.toml", None, "render.width", "render.width is a string"),
        ("pipeline_missing_mesh.toml", None, "nowhere.obj", "the scene's mesh does not exist"),
    ]),
}
# fmt: on


def register_cases() -> None:
    for command, (rest, table) in FAMILIES.items():
        for source, file, expect, why in table:
            args = [command, f"{{bad}}/{source}", *rest]
            case(Path(source).stem, args, file or source, expect, why)
    mp = FAMILIES["map"][0]
    good_mesh = "{bad}/mesh_good.obj"
    case(
        "scene_truncated",
        ["map", good_mesh, *mp, "--scene", "{bad}/scene_truncated.usda"],
        "scene_truncated.usda",
        "cannot open USD scene",
        "USD text cut off",
    )
    case(
        "scene_focal_zero",
        ["map", good_mesh, *mp, "--scene", "{bad}/scene_focal_zero.usda"],
        "scene_focal_zero.usda",
        "focal",
        "a camera with focalLength 0",
    )
    case(
        "pipeline_unknown_capture_material",
        ["run", "{bad}/pipeline_unknown_capture_material.toml"],
        "pipeline_unknown_capture_material.toml",
        "velvet",
        "the capture stage names a material that does not exist",
    )
    case(
        "capture_unknown_material",
        ["capture", "--material", "velvet", "--grid", "coarse", "--size", "8", "--out", "{out}/c"],
        "--material",
        "velvet",
        "no such procedural material",
    )
    case(
        "analyze_not_a_store",
        ["analyze", "{bad}/mesh_good.obj"],
        "mesh_good.obj",
        "not an hdt store",
        "a mesh given where a store is expected",
    )
    case(
        "synthesize_unanalysed",
        ["synthesize", "{store}", "--size", "8", "--patch", "4", "--overlap", "2"],
        "store.hdt",
        "no analysis",
        "synthesis needs `hdt analyze` first",
    )


def readme() -> str:
    lines = [
        "# Bad-input corpus",
        "",
        "Tiny broken inputs, each with the command that must refuse it: exit code 2, one",
        "line `error: <file>: ...` on stderr naming the file and the problem, no",
        "traceback, nothing left on disk. Generated by `make_corpus.py` (do not edit by",
        "hand: change the script and rerun it); run by",
        "`tests/test_reliability_bad_inputs.py`. Placeholders: `{bad}` this folder,",
        "`{store}` a valid small store, `{out}` an empty folder.",
        "",
        "| case | command | names | message contains | what is wrong |",
        "|---|---|---|---|---|",
    ]
    for name, c in CASES.items():
        cmd = "hdt " + " ".join(c["args"])
        why = c["why"] + (f" (**known bug**: {c['known_bug']})" if "known_bug" in c else "")
        lines.append(f"| {name} | `{cmd}` | `{c['file']}` | `{c['expect']}` | {why} |")
    return "\n".join(lines) + "\n"


def write(folder: Path) -> list[str]:
    """Write the corpus into ``folder``; returns the names written."""
    CASES.clear()
    register_cases()
    content = files()
    content["cases.json"] = json_text(CASES)
    content["README.md"] = readme().encode()
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in content.items():
        (folder / name).write_bytes(data)
    return sorted(content)


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE
    names = write(target)
    print(f"wrote {len(names)} files to {target}")
