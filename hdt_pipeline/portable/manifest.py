"""The manifest of a portable package (``manifest.json``, schema ``hdt.portable/1``).

Reading a package checks the manifest against ``schemas/portable.schema.json``
and every texture it names against what the manifest says (present,
resolution, channels), so a renderer never starts on a package whose files
disagree. The layout itself is described in :mod:`hdt_pipeline.portable`.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError
from ..schemas import validate

MANIFEST = "manifest.json"
SCHEMA = "hdt.portable/1"
#: the direction maps (of the view set, of the light set) and their three files each
MAP_SETS = ("view", "light")
MAP_PARTS = ("taps", "weights", "slopes")
#: the textures a package holds (keys of the manifest's ``files``)
TEXTURE_KEYS = (
    "atlas",
    "source_map",
    *(f"{s}_{part}" for s in MAP_SETS for part in MAP_PARTS),
    "cells",
)


def expected_shapes(doc: dict) -> dict[str, tuple[int, int, int]]:
    """What each texture of the manifest must be: key -> (width, height, channels)."""
    a, ex = doc["atlas"], doc["exemplar"]
    rows = -(-a["cells"] // a["columns"])
    n = doc["maps"]["size"]
    return {
        "atlas": (a["columns"] * ex["width"], rows * ex["height"], 3),
        "source_map": (doc["tile"]["width"], doc["tile"]["height"], 3),
        **{f"{s}_{part}": (n, n, 3) for s in MAP_SETS for part in MAP_PARTS},
        "cells": (len(doc["light_directions"]), len(doc["view_directions"]), 3),
    }


def read_manifest(folder: str | Path) -> dict:
    """The manifest of the package in ``folder``, checked with its textures.

    Raises
    ------
    InputError : no manifest, a manifest off its schema, a texture missing or of
        another resolution or channel count than the manifest says.
    """
    import OpenImageIO as oiio

    folder = Path(folder)
    path = folder / MANIFEST
    if not path.is_file():
        raise InputError(str(folder), f"not a portable package: no {MANIFEST}")
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(str(path), f"unreadable manifest: {exc}") from None
    validate(doc, "portable", path)
    for key, (w, h, c) in expected_shapes(doc).items():
        tex = folder / doc["files"][key]
        where = f"files.{key}"
        if not tex.is_file():
            raise InputError(str(path), f"texture {tex.name} is missing", field=where)
        inp = oiio.ImageInput.open(str(tex))
        if inp is None:
            raise InputError(str(tex), "cannot open texture", field=where)
        spec = inp.spec()
        inp.close()
        if (spec.width, spec.height, spec.nchannels) != (w, h, c):
            raise InputError(
                str(tex),
                f"is {spec.width}x{spec.height}x{spec.nchannels}, the manifest says {w}x{h}x{c}",
                field=where,
            )
    return doc
