"""Byte layout of the Bonn UBO2014 ``.btf`` files: header parsing and encoding.

Checked against the Bonn group's MATLAB reader/writer (``cgbonn/btflib``,
``read_meta_data.m``, ``read_bidir_sampling.m``, ``read_ubo_dfmf.m``,
``read_ubo_fmf.m``, ``write_ubo_dfmf.m``) and the C++ header ``btf.hh`` that
``btf-extractor`` ships. Everything is little-endian.

File layout
-----------
signature
    ``!DFMF08FC`` (DFMF: one factorization per colour channel), ``!FMF12FCE``
    (FMF1) or ``!FMF06FC`` (FMF0: one factorization, the channels interleaved in
    the rows of U), each optionally followed by ``R`` (a rotation table follows
    the texture size). ``!PVF06FC`` and ``!BDIF06R2!`` are Bonn layouts this
    reader does not decode.
meta data
    ``u32 size`` (bytes of this block, the field itself included), ``u32 version``,
    three 80-byte strings (measurement setup, image sensor, light source),
    ``f32 ppmm``, ``3 x f32`` RGB scale; version > 1: ``u32 cosine_flag``
    (cos(theta_light) is multiplied into the values); version > 2: ``u32 n`` +
    ``n`` bytes of XML; version > 3: ``u32 n_channels`` and per channel ``u32 n`` +
    ``n`` bytes of name (otherwise 3 channels R, G, B).
directions
    ``u32 n_views``; per view ``2 x f32`` (inclination from the normal, azimuth),
    ``u32 n_lights`` and ``n_lights x 2 x f32`` (the same light table repeated
    for every view), radians.
texture size
    ``u32 width``, ``u32 height``; with ``R``: ``u32 n`` + ``n x 9 x f32`` rotations.
DFMF body
    ``u32 K`` (the largest per-channel count), ``i32 colour_model``,
    ``3 x f32`` colour mean, ``9 x f32`` colour transform (row-major); per channel
    ``u8 scalar_size`` (2 half, 4 float, 8 double), ``u32 K_c``, ``u32 rows``
    (= n_views * n_lights), ``u32 cols`` (= width * height), ``K_c`` singular values,
    U (``rows x K_c``, components fastest), S*V (``cols x K_c``).
FMF body
    FMF1 only: ``u8 header_version``; >= 1: ``u32 dynamic_range_reduction``
    (non-zero: the factorized values are ``log(x + 1e-5)``, decoded
    ``exp(.) - 1e-5``, btflib's ``restore_dynamic_range.m`` and
    ``BTFFetchSpectrum``); >= 2: ``u32 width, u32 height`` of a height map, then
    ``width * height`` half scalars, row-major (btflib writes ``0, 0``: none).
    Then ``u32 K``, ``u8 scalar_size``, ``u32 K`` again, ``u32 rows``, ``u32 cols``,
    ``K`` singular values, U (``rows x K``), S*V (``cols x K``). Two orientations
    (btflib's ``decode_fmf_texture.m`` tells them by ``rows``):
    ``rows = n_views * n_lights * n_channels`` (row ``condition * n_channels + c``)
    and ``cols = width * height``: the conditions in U (the one ``btf.hh`` loads);
    or ``rows = width * height * n_channels`` (row ``texel * n_channels + c``) and
    ``cols = n_views * n_lights``: the texels in U (``fmf_transposed``). When both
    counts agree the first is taken, as btflib does.

The file ends with the last plane; trailing bytes are an error (as in both
reference readers).
"""

from __future__ import annotations

import dataclasses
import html
import re
import struct

import numpy as np

from ..errors import FormatError

#: Signature prefix -> (layout, has the FMF1 header-version byte).
SIGNATURES: dict[bytes, tuple[str, bool]] = {
    b"!DFMF08FC": ("DFMF", False),
    b"!FMF12FCE": ("FMF", True),
    b"!FMF06FC": ("FMF", False),
}
#: Bonn layouts recognised but not decoded.
UNSUPPORTED_SIGNATURES: dict[bytes, str] = {b"!PVF06FC": "PVF", b"!BDIF06R2!": "BDI"}
#: The signature the writer uses (DFMF with an (empty) rotation table, as btflib writes).
DFMF_SIGNATURE = b"!DFMF08FCR"
#: The FMF1 signature the writer uses (with an (empty) rotation table, as btflib writes).
FMF1_SIGNATURE = b"!FMF12FCER"
#: The FMF header version the writer uses (dynamic-range flag and height map present).
FMF_HEADER_VERSION = 2

#: Colour models decoded: 0 plain channels, 11 log-luminance with chroma divided by Y.
COLOR_MODEL_RGB = 0
COLOR_MODEL_YLOG_UV_DIV_Y = 11
COLOR_MODELS = {COLOR_MODEL_RGB: "RGB", COLOR_MODEL_YLOG_UV_DIV_Y: "log-luminance + chroma / Y"}
#: Scalar size (bytes) -> numpy dtype.
SCALAR_DTYPES = {2: np.dtype("<f2"), 4: np.dtype("<f4"), 8: np.dtype("<f8")}
#: Meta-data struct versions understood.
META_VERSIONS = (1, 2, 3, 4)
_SETUP_CHARS = 80


@dataclasses.dataclass(frozen=True)
class Planes:
    """Where one factorization's matrices lie in the file.

    Attributes
    ----------
    scalar_size : 2 (half), 4 (float) or 8 (double)
    components : K, the columns of U and S*V
    rows : rows of U (conditions; conditions x channels for FMF)
    cols : rows of S*V (texels, ``y * width + x``)
    s_offset, u_offset, sxv_offset : byte offsets of the singular values, U and S*V
    """

    scalar_size: int
    components: int
    rows: int
    cols: int
    s_offset: int
    u_offset: int
    sxv_offset: int

    @property
    def dtype(self) -> np.dtype:
        return SCALAR_DTYPES[self.scalar_size]

    @property
    def end(self) -> int:
        """Byte offset just past S*V."""
        return self.sxv_offset + self.cols * self.components * self.scalar_size


@dataclasses.dataclass(frozen=True)
class BtfHeader:
    """Everything in a ``.btf`` file but the factor matrices.

    Attributes
    ----------
    path : the file
    layout : "DFMF" or "FMF"
    signature : the signature as read, e.g. "!DFMF08FCR"
    version : meta-data struct version (1..4)
    measurement_setup, image_sensor, light_source : the three setup strings
    ppmm : texels per millimetre
    rgb_scale : (3,) the RGB scale factors of the meta data (informative, not applied)
    cosine_flag : cos(theta_light) is already multiplied into the values
    xml : the measurement XML ("" if none)
    channel_names : one name per channel
    views, lights : (n, 2) float64 (inclination, azimuth) radians, as stored
    width, height : texture size in texels
    rotations : (n, 3, 3) float32 local-frame rotations (often none)
    color_model : 0 or 11 (DFMF; always 0 for FMF)
    color_mean : (3,) float64, color_transform : (3, 3) float64 (stored, unused by 0 and 11)
    dynamic_range_reduction : non-zero: values are stored as log(x + 1e-5) (FMF1 only)
    height_map : (h, w) float32 FMF1 height map ((0, 0) if none; informative)
    fmf_transposed : FMF only: U's rows are texels x channels, S*V's rows conditions
    components : the header's component count (DFMF: the largest per channel)
    planes : one :class:`Planes` per channel (DFMF) or one shared by all (FMF)
    """

    path: str
    layout: str
    signature: str
    version: int
    measurement_setup: str
    image_sensor: str
    light_source: str
    ppmm: float
    rgb_scale: tuple[float, float, float]
    cosine_flag: bool
    xml: str
    channel_names: tuple[str, ...]
    views: np.ndarray
    lights: np.ndarray
    width: int
    height: int
    rotations: np.ndarray
    color_model: int
    color_mean: np.ndarray
    color_transform: np.ndarray
    dynamic_range_reduction: int
    height_map: np.ndarray
    fmf_transposed: bool
    components: int
    planes: tuple[Planes, ...]

    @property
    def n_channels(self) -> int:
        return len(self.channel_names)

    @property
    def n_views(self) -> int:
        return int(self.views.shape[0])

    @property
    def n_lights(self) -> int:
        return int(self.lights.shape[0])

    @property
    def n_conditions(self) -> int:
        return self.n_views * self.n_lights


class _Cursor:
    """Sequential little-endian reads from a byte buffer; past the end is a FormatError."""

    def __init__(self, buf, path: str) -> None:
        self.buf = buf
        self.size = len(buf)
        self.pos = 0
        self.path = path

    def need(self, n: int, field: str) -> None:
        if self.pos + n > self.size:
            raise FormatError(
                self.path,
                f"truncated: needs {n} bytes at offset {self.pos}, "
                f"the file has {self.size - self.pos} left",
                field=field,
            )

    def unpack(self, fmt: str, field: str) -> tuple:
        n = struct.calcsize("<" + fmt)
        self.need(n, field)
        out = struct.unpack_from("<" + fmt, self.buf, self.pos)
        self.pos += n
        return out

    def u8(self, field: str) -> int:
        return self.unpack("B", field)[0]

    def u32(self, field: str) -> int:
        return self.unpack("I", field)[0]

    def i32(self, field: str) -> int:
        return self.unpack("i", field)[0]

    def floats(self, n: int, field: str) -> np.ndarray:
        self.need(4 * n, field)
        out = np.frombuffer(self.buf, dtype="<f4", count=n, offset=self.pos).astype(np.float64)
        self.pos += 4 * n
        return out

    def text(self, n: int, field: str) -> str:
        self.need(n, field)
        raw = bytes(self.buf[self.pos : self.pos + n])
        self.pos += n
        return raw.split(b"\0", 1)[0].decode("latin-1")

    def skip(self, n: int, field: str) -> None:
        self.need(n, field)
        self.pos += n


def _signature(cur: _Cursor) -> tuple[str, bool, bool, str]:
    """(layout, fmf1 header flag, rotations flag, signature text) at the start of the file."""
    head = bytes(cur.buf[:16])
    for sig, name in UNSUPPORTED_SIGNATURES.items():
        if head.startswith(sig):
            raise FormatError(
                cur.path,
                f"Bonn {name} layout ({sig.decode()}) is not supported; "
                "expected DFMF or FMF (UBO2014 .btf)",
                field="signature",
            )
    for sig, (layout, fmf1) in sorted(SIGNATURES.items(), key=lambda kv: -len(kv[0])):
        if head.startswith(sig):
            cur.pos = len(sig)
            rotations = head[len(sig) : len(sig) + 1] == b"R"
            cur.pos += int(rotations)
            return layout, fmf1, rotations, head[: cur.pos].decode("latin-1")
    shown = head[:10].decode("latin-1", errors="replace")
    raise FormatError(
        cur.path,
        f"wrong signature {shown!r}: expected '!DFMF08FC' or '!FMF' (a UBO2014 .btf file)",
        field="signature",
    )


def _meta(cur: _Cursor) -> dict:
    start = cur.pos
    size = cur.u32("meta.size")
    version = cur.u32("meta.version")
    if version not in META_VERSIONS:
        raise FormatError(
            cur.path,
            f"unsupported meta-data version {version}; expected 1 to 4",
            field="meta.version",
        )
    out: dict = {"version": version}
    out["measurement_setup"] = cur.text(_SETUP_CHARS, "meta.measurement_setup")
    out["image_sensor"] = cur.text(_SETUP_CHARS, "meta.image_sensor")
    out["light_source"] = cur.text(_SETUP_CHARS, "meta.light_source")
    out["ppmm"] = float(cur.floats(1, "meta.ppmm")[0])
    out["rgb_scale"] = tuple(float(v) for v in cur.floats(3, "meta.rgb_scale"))
    out["cosine_flag"] = bool(cur.u32("meta.cosine_flag")) if version > 1 else False
    out["xml"] = cur.text(cur.u32("meta.xml_size"), "meta.xml") if version > 2 else ""
    names: tuple[str, ...] = ("R", "G", "B")
    if version > 3:
        n = cur.u32("meta.n_channels")
        if not 1 <= n <= 1024:
            raise FormatError(
                cur.path, f"{n} channels; expected 1 to 1024", field="meta.n_channels"
            )
        names = tuple(
            cur.text(cur.u32(f"channel_names[{c}]"), f"channel_names[{c}]") for c in range(n)
        )
    out["channel_names"] = names
    if cur.pos - start != size:
        raise FormatError(
            cur.path,
            f"meta-data size says {size} bytes but its fields take {cur.pos - start}",
            field="meta.size",
        )
    return out


def _directions(cur: _Cursor) -> tuple[np.ndarray, np.ndarray]:
    n_views = cur.u32("n_views")
    if n_views == 0:
        raise FormatError(cur.path, "no view directions", field="n_views")
    cur.need(12 * n_views, "views")
    views = np.zeros((n_views, 2))
    lights = None
    for v in range(n_views):
        views[v] = cur.floats(2, f"views[{v}]")
        n_lights = cur.u32(f"views[{v}].n_lights")
        if lights is None:
            if n_lights == 0:
                raise FormatError(cur.path, "no light directions", field="views[0].n_lights")
            lights = cur.floats(2 * n_lights, "lights").reshape(n_lights, 2)
        elif n_lights != lights.shape[0]:
            raise FormatError(
                cur.path,
                f"{n_lights} light directions; view 0 has {lights.shape[0]} "
                "(the light table must be the same for every view)",
                field=f"views[{v}].n_lights",
            )
        else:
            cur.skip(8 * n_lights, f"views[{v}].lights")
    return views, lights


def _planes(
    cur: _Cursor, field: str, scalar_size: int, components: int, rows: int, cols: int
) -> Planes:
    s_offset = cur.pos
    planes = Planes(
        scalar_size=scalar_size,
        components=components,
        rows=rows,
        cols=cols,
        s_offset=s_offset,
        u_offset=s_offset + components * scalar_size,
        sxv_offset=s_offset + (1 + rows) * components * scalar_size,
    )
    for name, offset, n in (
        ("S", s_offset, components),
        ("U", planes.u_offset, rows * components),
        ("SxV", planes.sxv_offset, cols * components),
    ):
        cur.pos = offset
        cur.need(n * scalar_size, f"{field}.{name}")
    cur.pos = planes.end
    return planes


def _scalar_size(cur: _Cursor, value: int, field: str) -> int:
    if value not in SCALAR_DTYPES:
        raise FormatError(
            cur.path, f"scalar size {value}; expected 2 (half), 4 or 8 bytes", field=field
        )
    return value


def _check_count(cur: _Cursor, value: int, expected: int, field: str, what: str) -> None:
    if value != expected:
        raise FormatError(cur.path, f"{value} {what}; expected {expected}", field=field)


def _dfmf_body(cur: _Cursor, n_channels: int, n_rows: int, n_cols: int) -> dict:
    components = cur.u32("components")
    color_model = cur.i32("color_model")
    if color_model not in COLOR_MODELS:
        raise FormatError(
            cur.path,
            f"unsupported colour model {color_model}; "
            "expected 0 (RGB) or 11 (log-luminance + chroma)",
            field="color_model",
        )
    if color_model == COLOR_MODEL_YLOG_UV_DIV_Y and n_channels != 3:
        raise FormatError(
            cur.path,
            f"colour model 11 needs 3 channels, the file has {n_channels}",
            field="color_model",
        )
    mean = cur.floats(3, "color_mean")
    transform = cur.floats(9, "color_transform").reshape(3, 3)
    planes = []
    for c in range(n_channels):
        field = f"channels[{c}]"
        size = _scalar_size(cur, cur.u8(f"{field}.scalar_size"), f"{field}.scalar_size")
        k = cur.u32(f"{field}.components")
        if not 1 <= k <= components:
            raise FormatError(
                cur.path,
                f"inconsistent component counts: channel {c} has {k}, "
                f"the header says 1 to {components}",
                field=f"{field}.components",
            )
        rows = cur.u32(f"{field}.rows")
        _check_count(cur, rows, n_rows, f"{field}.rows", "rows (conditions)")
        cols = cur.u32(f"{field}.cols")
        _check_count(cur, cols, n_cols, f"{field}.cols", "columns (texels)")
        planes.append(_planes(cur, field, size, k, rows, cols))
    return {
        "components": components,
        "color_model": color_model,
        "color_mean": mean,
        "color_transform": transform,
        "dynamic_range_reduction": 0,
        "height_map": np.zeros((0, 0), np.float32),
        "fmf_transposed": False,
        "planes": tuple(planes),
    }


def _fmf_body(cur: _Cursor, fmf1: bool, n_channels: int, n_rows: int, n_cols: int) -> dict:
    drr = 0
    height_map = np.zeros((0, 0), np.float32)
    if fmf1:
        version = cur.u8("fmf.header_version")
        if version >= 3:
            raise FormatError(
                cur.path,
                f"unsupported FMF header version {version}; expected 0 to 2",
                field="fmf.header_version",
            )
        if version >= 1:
            drr = cur.u32("fmf.dynamic_range_reduction")
        if version >= 2:
            hw, hh = cur.unpack("II", "fmf.height_map_size")
            cur.need(2 * hw * hh, "fmf.height_map")
            bits = np.frombuffer(cur.buf, "<u2", count=hw * hh, offset=cur.pos)
            height_map = bits.view(np.float16).astype(np.float32).reshape(hh, hw)
            cur.pos += 2 * hw * hh
    components = cur.u32("components")
    size = _scalar_size(cur, cur.u8("scalar_size"), "scalar_size")
    k = cur.u32("fmf.components")
    if k != components or k == 0:
        raise FormatError(
            cur.path,
            f"inconsistent component counts: {components} in the header, {k} before the planes",
            field="fmf.components",
        )
    rows = cur.u32("rows")
    cols = cur.u32("cols")
    transposed = (rows, cols) != (n_rows * n_channels, n_cols)
    if transposed and (rows, cols) != (n_cols * n_channels, n_rows):
        raise FormatError(
            cur.path,
            f"{rows} x {cols} factor rows x columns; expected "
            f"{n_rows * n_channels} x {n_cols} (conditions x channels, texels) or "
            f"{n_cols * n_channels} x {n_rows} (texels x channels, conditions)",
            field="rows",
        )
    return {
        "components": components,
        "color_model": COLOR_MODEL_RGB,
        "color_mean": np.zeros(3),
        "color_transform": np.eye(3),
        "dynamic_range_reduction": drr,
        "height_map": height_map,
        "fmf_transposed": transposed,
        "planes": (_planes(cur, "planes", size, k, rows, cols),),
    }


def parse_header(buf, path: str) -> BtfHeader:
    """Parse and check the header of a ``.btf`` file held in ``buf`` (bytes, mmap or memmap).

    Every plane's extent is checked against the buffer's length, so a header that
    parses describes matrices that are all there.

    Raises
    ------
    FormatError : wrong signature, truncated file, inconsistent counts, unsupported
        colour model / scalar size / layout, trailing bytes; naming ``path`` and the field.
    """
    cur = _Cursor(buf, path)
    layout, fmf1, has_rotations, signature = _signature(cur)
    meta = _meta(cur)
    views, lights = _directions(cur)
    width = cur.u32("width")
    height = cur.u32("height")
    if width == 0 or height == 0:
        raise FormatError(path, f"texture size {width} x {height}; expected >= 1", field="width")
    rotations = np.zeros((0, 3, 3), np.float32)
    if has_rotations:
        n_rot = cur.u32("n_rotations")
        rotations = cur.floats(9 * n_rot, "rotations").reshape(n_rot, 3, 3).astype(np.float32)
    n_channels = len(meta["channel_names"])
    n_rows = views.shape[0] * lights.shape[0]
    n_cols = width * height
    if layout == "DFMF":
        body = _dfmf_body(cur, n_channels, n_rows, n_cols)
    else:
        body = _fmf_body(cur, fmf1, n_channels, n_rows, n_cols)
    if cur.pos != cur.size:
        raise FormatError(
            path,
            f"{cur.size - cur.pos} trailing bytes after the last plane (offset {cur.pos})",
            field="planes",
        )
    views.setflags(write=False)
    lights.setflags(write=False)
    return BtfHeader(
        path=path,
        layout=layout,
        signature=signature,
        width=width,
        height=height,
        views=views,
        lights=lights,
        rotations=rotations,
        **meta,
        **body,
    )


#: The XML element our writer puts in the meta data: the colour space of the values.
_COLORSPACE_XML = re.compile(r'<hdt_pipeline\b[^>]*\bcolorspace="([^"]+)"')


def colorspace_xml(colorspace: str) -> str:
    """The meta-data XML naming the OCIO colour space of a file's values."""
    return f'<hdt_pipeline colorspace="{html.escape(colorspace, quote=True)}"/>'


def declared_colorspace(header: BtfHeader) -> str | None:
    """The colour space :func:`colorspace_xml` declared in ``header.xml``, or None."""
    m = _COLORSPACE_XML.search(header.xml)
    return html.unescape(m.group(1)) if m else None


# --------------------------------------------------------------------------- encoding
def _fixed(text: str, field: str) -> bytes:
    raw = text.encode("latin-1")
    if len(raw) > _SETUP_CHARS:
        raise FormatError(None, f"longer than {_SETUP_CHARS} characters", field=field)
    return raw.ljust(_SETUP_CHARS, b"\0")


def _common_header(
    signature: bytes,
    *,
    views: np.ndarray,
    lights: np.ndarray,
    width: int,
    height: int,
    channel_names: tuple[str, ...],
    cosine_flag: bool,
    xml: str = "",
    measurement_setup: str = "",
    image_sensor: str = "",
    light_source: str = "",
    ppmm: float = 1.0,
) -> bytes:
    """Signature, meta data (version 4), direction tables, texture size, no rotations."""
    names = [n.encode("latin-1") for n in channel_names]
    xml_raw = xml.encode("utf-8")
    body = [
        struct.pack("<I", 4),
        _fixed(measurement_setup, "measurement_setup"),
        _fixed(image_sensor, "image_sensor"),
        _fixed(light_source, "light_source"),
        struct.pack("<4f", ppmm, 1.0, 1.0, 1.0),
        struct.pack("<I", int(bool(cosine_flag))),
        struct.pack("<I", len(xml_raw)),
        xml_raw,
        struct.pack("<I", len(names)),
        *(struct.pack("<I", len(n)) + n for n in names),
    ]
    meta = b"".join(body)
    meta = struct.pack("<I", 4 + len(meta)) + meta
    light_table = struct.pack("<I", lights.shape[0]) + np.asarray(lights, "<f4").tobytes()
    dirs = [struct.pack("<I", views.shape[0])]
    for v in np.asarray(views, "<f4"):
        dirs.append(v.tobytes() + light_table)
    return signature + meta + b"".join(dirs) + struct.pack("<III", width, height, 0)


def encode_dfmf_header(*, components: int, color_model: int = COLOR_MODEL_RGB, **common) -> bytes:
    """Bytes of a DFMF file up to its first channel (signature ``!DFMF08FCR``, meta version 4).

    Parameters
    ----------
    components : the largest per-channel component count
    color_model : 0 (RGB) or 11 (log-luminance + chroma / Y, 3 channels)
    common : the keywords of :func:`_common_header` (views, lights (n, 2) float
        (inclination, azimuth) radians, width, height, channel_names, cosine_flag,
        xml, measurement_setup, image_sensor, light_source, ppmm)
    Colour mean 0, identity transform (neither used by models 0 and 11), no rotations.
    """
    tail = [
        struct.pack("<Ii", components, color_model),
        np.zeros(3, "<f4").tobytes(),
        np.eye(3, dtype="<f4").tobytes(),
    ]
    return _common_header(DFMF_SIGNATURE, **common) + b"".join(tail)


def encode_fmf_header(
    *,
    components: int,
    scalar_size: int,
    rows: int,
    cols: int,
    dynamic_range_reduction: bool,
    **common,
) -> bytes:
    """Bytes of an FMF1 file up to its singular values, as btflib's ``write_ubo_fmf.m``.

    Signature :data:`FMF1_SIGNATURE`, meta version 4, FMF header version 2
    (dynamic-range reduction flag, an empty height map), then ``K``, the scalar
    size, ``K``, ``rows`` and ``cols`` of the one factorization (either orientation:
    the module docstring). ``common``: as :func:`encode_dfmf_header`.
    """
    fmf = struct.pack("<BIII", FMF_HEADER_VERSION, int(bool(dynamic_range_reduction)), 0, 0)
    sizes = struct.pack("<IBIII", components, scalar_size, components, rows, cols)
    return _common_header(FMF1_SIGNATURE, **common) + fmf + sizes


def encode_planes_header(scalar_size: int, components: int, rows: int, cols: int) -> bytes:
    """The per-channel DFMF fields before the singular values."""
    return struct.pack("<BIII", scalar_size, components, rows, cols)
