"""What a capture holds: its images, their conditions, colour spaces and exposures.

Four kinds of source are read into the same :class:`Capture`:

``capture.json``
    A manifest (schema ``hdt.capture/1``, ``schemas/capture.schema.json``). Image
    paths are relative to the manifest's folder. The manifest's order is kept.
    A folder holding a ``capture.json`` is read through that manifest.
a folder of Bonn/UTIA-named images
    ``tl{theta_light}_pl{phi_light}_tv{theta_view}_pv{phi_view}.{ext}``, angles
    in degrees (``tl015_pl030_tv000_pv000.exr``; decimals and a sign allowed).
    The colour space must be given (``--colorspace``); files that do not match
    the pattern are ignored. Conditions are ordered by (theta_v, phi_v,
    theta_l, phi_l) ascending, which is the order of the named grids.
a UBO2003 / ATRIUM ``.zip`` or a UBO2014 ``.btf``
    read in place (:mod:`.containers`): one entry per archive member or per
    condition of the factorized file.

Parsing checks only what needs no image file: JSON syntax, the schema and an
empty image list. Angles, duplicates and the files themselves are checked in
:mod:`.validate`, which collects every problem before anything is written.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from pathlib import Path

from ..errors import InputError, SchemaError
from ..schemas import load_schema
from ..schemas import validate as validate_schema

MANIFEST_NAME = "capture.json"
SCHEMA = "capture"
#: Bonn/UTIA file name: light angles first, then view angles, degrees.
BONN_NAME = re.compile(
    r"^tl(?P<tl>[-+]?\d+(?:\.\d+)?)_pl(?P<pl>[-+]?\d+(?:\.\d+)?)"
    r"_tv(?P<tv>[-+]?\d+(?:\.\d+)?)_pv(?P<pv>[-+]?\d+(?:\.\d+)?)\.(?P<ext>[A-Za-z0-9]+)$"
)
#: Order of the four angles everywhere (a condition row), as manifest keys.
ANGLE_KEYS = ("theta_view", "phi_view", "theta_light", "phi_light")
#: The command-line option that sets a capture-wide colour space.
OPTION = "--colorspace"


@dataclasses.dataclass(frozen=True)
class Entry:
    """One image of a capture.

    Attributes
    ----------
    file : Path of the image
    angles_deg : (theta_view, phi_view, theta_light, phi_light) degrees, as declared
    colorspace : OCIO name of the image's encoding (per image or capture-wide)
    exposure : factor applied to the scene-linear values, > 0
    where : the field that declared the image, for messages
        (``images[3]`` in a manifest, the file name in a folder)
    colorspace_from : where ``colorspace`` was declared: ``images[3].colorspace``,
        ``colorspace`` (the manifest's top level) or ``--colorspace``
    member : None for an image file; the member name inside a zip archive
        (``file`` is then the archive); the row of a condition in a ``.btf``
        (``file`` is then the ``.btf``)
    """

    file: Path
    angles_deg: tuple[float, float, float, float]
    colorspace: str
    exposure: float
    where: str
    colorspace_from: str
    member: str | int | None = None

    @property
    def name(self) -> str:
        """The image's own name: the file's, the archive member's, or ``condition I``."""
        if self.member is None:
            return self.file.name
        return self.member if isinstance(self.member, str) else f"condition {self.member}"

    def located(self, field: str | None) -> tuple[str, str | None]:
        """(file, field) of a problem with this image: inside a container the field
        is the member (the problem's text says what is wrong)."""
        return str(self.file), (field if self.member is None else self.name)


@dataclasses.dataclass(frozen=True)
class Capture:
    """A parsed capture source.

    Attributes
    ----------
    source : the manifest file, or the folder of Bonn-named images
    kind : "manifest", "folder", "archive" (UBO2003/ATRIUM zip) or "btf" (UBO2014)
    entries : the images, in ingest order
    ocio_config : the manifest's OCIO config (resolved against its folder), or None
    material, grid : as declared by the manifest ("" / None when absent)
    digest : sha256 of the manifest bytes, or of the folder's sorted file list
        (a zip: of its member names and CRCs; a ``.btf``: the file's CRC-32C)
    ignored : files of a folder source that do not match the Bonn pattern
    layer : the image layer to read (``diffuse`` of ``diffuse.R, ...``; None: unlayered)
    layer_from : where ``layer`` was chosen (``--channels`` or the manifest's ``channels``)
    """

    source: Path
    kind: str
    entries: tuple[Entry, ...]
    ocio_config: str | None = None
    material: str = ""
    grid: str | None = None
    digest: str = ""
    ignored: tuple[str, ...] = ()
    layer: str | None = None
    layer_from: str = "--channels"


def parse_bonn_name(name: str) -> tuple[float, float, float, float] | None:
    """Angles of a Bonn/UTIA file name as (theta_v, phi_v, theta_l, phi_l) degrees, or None."""
    m = BONN_NAME.match(name)
    if m is None:
        return None
    return float(m["tv"]), float(m["pv"]), float(m["tl"]), float(m["pl"])


def load_capture(
    source: str | Path, colorspace: str | None = None, layer: str | None = None
) -> Capture:
    """Read a capture source: a manifest file, a folder (with or without
    ``capture.json``), a Bonn ``.zip`` archive or a ``.btf`` file.

    Parameters
    ----------
    source : ``capture.json`` (any name), a folder, ``ARCHIVE.zip`` or ``FILE.btf``
    colorspace : capture-wide colour space; overrides the manifest's top-level
        ``colorspace`` (per-image ones still win); required for a folder without
        a manifest; for a zip or a .btf it overrides the colour space its format implies.
    layer : the image layer to read (``--channels``); overrides the manifest's ``channels``.

    Raises
    ------
    InputError : missing source, invalid JSON, no images, no colour space.
    SchemaError : a manifest that fails ``hdt.capture/1``.
    """
    source = Path(source)
    if source.is_dir():
        if (source / MANIFEST_NAME).is_file():
            capture = load_manifest(source / MANIFEST_NAME, colorspace)
        else:
            capture = scan_folder(source, colorspace)
    elif not source.exists():
        raise InputError(
            str(source), "capture source not found (a capture.json, a folder, a .zip or a .btf)"
        )
    elif source.suffix.lower() in (".zip", ".btf"):
        from .containers import scan_container

        capture = scan_container(source, colorspace)
    else:
        capture = load_manifest(source, colorspace)
    if layer:
        capture = dataclasses.replace(capture, layer=layer, layer_from="--channels")
    return capture


#: Keywords :func:`_items_valid` evaluates itself; any other in the item schema
#: sends the manifest to jsonschema whole.
_ITEM_KEYWORDS = {"type", "minLength", "exclusiveMinimum", "minimum", "maximum", "description"}


def _value_valid(value: object, prop: dict) -> bool:
    kind = prop.get("type")
    if kind == "string":
        return isinstance(value, str) and len(value) >= prop.get("minLength", 0)
    if kind != "number" or isinstance(value, bool) or not isinstance(value, int | float):
        return False
    return (
        ("exclusiveMinimum" not in prop or value > prop["exclusiveMinimum"])
        and ("minimum" not in prop or value >= prop["minimum"])
        and ("maximum" not in prop or value <= prop["maximum"])
    )


def _items_valid(items: object) -> bool:
    """True only if every image entry passes the schema's item rules (checked in Python).

    A fast path for long manifests (jsonschema takes ~0.1 ms per entry): False
    when unsure, including when the item schema uses a keyword not handled here.
    """
    schema = load_schema(SCHEMA)["properties"]["images"]["items"]
    props = schema["properties"]
    simple = set(schema) <= {"type", "required", "properties", "additionalProperties"} and all(
        set(p) <= _ITEM_KEYWORDS for p in props.values()
    )
    if not simple or schema.get("additionalProperties", True) is not False:
        return False
    if not isinstance(items, list):
        return False
    required = set(schema["required"])
    for item in items:
        if not isinstance(item, dict) or not required <= item.keys() <= props.keys():
            return False
        if not all(_value_valid(v, props[k]) for k, v in item.items()):
            return False
    return True


def check_schema(doc: object, path: Path) -> None:
    """Validate a manifest against ``hdt.capture/1``; raise SchemaError naming the field.

    When every image entry passes :func:`_items_valid`, jsonschema checks the
    document with its first image only; otherwise the whole document, so the
    message is always jsonschema's.
    """
    if isinstance(doc, dict) and _items_valid(doc.get("images")):
        doc = {**doc, "images": doc["images"][:1]}
    validate_schema(doc, SCHEMA, path)


def load_manifest(path: str | Path, colorspace: str | None = None) -> Capture:
    """Parse and schema-check a ``hdt.capture/1`` manifest (see :func:`load_capture`)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
        doc = json.loads(raw)
    except OSError as exc:
        raise InputError(str(path), f"cannot read manifest: {exc.strerror}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SchemaError(str(path), f"not valid JSON: {exc}") from None
    if isinstance(doc, dict) and doc.get("images") == []:
        raise InputError(str(path), "the manifest lists no images", field="images")
    check_schema(doc, path)
    default_cs, default_from = (
        (colorspace, OPTION) if colorspace else (doc["colorspace"], "colorspace")
    )
    base = path.parent
    entries = tuple(
        Entry(
            file=base / item["file"],
            angles_deg=tuple(float(item[k]) for k in ANGLE_KEYS),
            colorspace=item.get("colorspace", default_cs),
            exposure=float(item.get("exposure", 1.0)),
            where=f"images[{i}]",
            colorspace_from=f"images[{i}].colorspace" if "colorspace" in item else default_from,
        )
        for i, item in enumerate(doc["images"])
    )
    config = doc.get("ocio_config")
    if config is not None and not config.startswith("ocio://"):
        config = str(base / config)
    return Capture(
        source=path,
        kind="manifest",
        entries=entries,
        ocio_config=config,
        material=doc.get("material", ""),
        grid=doc.get("grid"),
        digest=hashlib.sha256(raw).hexdigest(),
        layer=doc.get("channels"),
        layer_from="channels",
    )


def scan_folder(folder: str | Path, colorspace: str | None) -> Capture:
    """Read a folder of Bonn/UTIA-named images (see :func:`load_capture`)."""
    folder = Path(folder)
    if not colorspace:
        raise InputError(
            str(folder),
            "a folder of images needs --colorspace NAME (the OCIO colour space of its files)",
            field="colorspace",
        )
    found, ignored = [], []
    for p in sorted(folder.iterdir()):
        if not p.is_file() or p.name.startswith("."):
            continue
        angles = parse_bonn_name(p.name)
        if angles is None:
            ignored.append(p.name)
        else:
            found.append((angles, p))
    if not found:
        raise InputError(
            str(folder),
            "no images named tl{theta_light}_pl{phi_light}_tv{theta_view}_pv{phi_view}.{ext}",
            field="images",
        )
    found.sort(key=lambda item: (item[0], item[1].name))
    entries = tuple(
        Entry(
            file=p,
            angles_deg=angles,
            colorspace=colorspace,
            exposure=1.0,
            where=p.name,
            colorspace_from=OPTION,
        )
        for angles, p in found
    )
    listing = "\n".join(p.name for _, p in found).encode()
    return Capture(
        source=folder,
        kind="folder",
        entries=entries,
        digest=hashlib.sha256(listing).hexdigest(),
        ignored=tuple(ignored),
    )
