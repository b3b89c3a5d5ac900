"""``write_viewer``: one self-contained HTML page drawing a store's or an asset's BTF in WebGL2.

The page (``viewer.html`` around ``viewer.js``) embeds everything it draws as
base64 arrays in one ``<script>`` (no network, no server, no file beside it):
the conditions within the budget (:mod:`.data`), the shapes (:mod:`.geometry`:
sphere, plane and, for an asset, its mesh with its camera), and the lights
(the asset's, or one distant light). ``viewer.js`` evaluates the BTF per pixel
as ``hdt_btf.osl`` does. The page's ``window.hdt`` object (``ready``,
``select``, ``setCamera``, ``setLights``, ``inspect``, ``benchFrames``) is what
the browser tests and the benchmark drive.
"""

from __future__ import annotations

import base64
import json
import math
import re
import time
from importlib import resources
from pathlib import Path

import numpy as np

from .. import atomic
from ..asset import read_asset
from ..errors import MeshError
from ..portable.writer import check_asset, light_parameters
from ..progress import ProgressFn
from ..store import open_store
from . import geometry
from .data import viewer_data
from .params import ViewParams

#: the camera of the sphere and the plane: position, target, up, vertical fov (degrees)
STUDIO_CAMERA = ((0.0, 0.0, 3.4), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 40.0)
#: the light of a store's page: distant, towards the light, radiance
STUDIO_LIGHT = {"kind": "distant", "vector": [0.4, 0.55, 0.73], "radiance": [1.0, 1.0, 1.0]}


#: a ``b64`` value the page's JSON holds in place of an array's bytes, spliced in as it is written
_BLOB = re.compile(r'"b64":"@blob(\d+)"')


class _Blobs(list):
    """The base64 bytes of a page's arrays, in the order :meth:`encoded` met them."""

    def encoded(self, a: np.ndarray) -> dict:
        """``{dtype, shape, b64}`` of an array (float16 kept, anything else as float32),
        its ``b64`` a placeholder for the bytes kept here."""
        a = np.ascontiguousarray(a, np.float16 if a.dtype == np.float16 else np.float32)
        self.append(base64.b64encode(a.view(np.uint8).reshape(-1)))
        return {"dtype": str(a.dtype), "shape": list(a.shape), "b64": f"@blob{len(self) - 1}"}

    def write(self, out, text: str) -> None:
        """Write ``text`` (UTF-8) with each placeholder's JSON pair given its bytes.

        base64 holds neither quotes nor ``</``: the bytes need no JSON or HTML
        escaping, so the file is the page with the strings embedded whole, without
        building it as one string.
        """
        parts = _BLOB.split(text)
        if len(parts) != 2 * len(self) + 1:
            raise ValueError(f"{len(self)} arrays, {len(parts) // 2} placeholders in the page")
        for k, part in enumerate(parts):
            if k % 2:
                out.write(b'"b64":"' + self[int(part)] + b'"')
            else:
                out.write(part.encode("utf-8"))


def _camera(pos, target, up, fov_deg: float) -> dict:
    return {
        "pos": [float(x) for x in pos],
        "target": [float(x) for x in target],
        "up": [float(x) for x in up],
        "fov": math.radians(fov_deg),
    }


def asset_camera(scene) -> dict:
    """The asset camera's first sample as the page's orbit camera (target: the mesh's centre
    projected on the view axis)."""
    m = scene.camera.matrices[0]
    pos, up, forward = m[3, :3], m[1, :3], -m[2, :3] / np.linalg.norm(m[2, :3])
    centre = scene.points.reshape(-1, 3).mean(axis=0)
    depth = max(float(np.dot(centre - pos, forward)), 1e-3)
    return _camera(pos, pos + depth * forward, up, scene.camera.fov_deg)


#: the shapes every page holds (an asset's page adds its mesh)
STUDIO_SHAPES = {"sphere": geometry.sphere, "plane": geometry.plane}


def _studio(shape: dict, blobs: _Blobs) -> dict:
    return {
        **{k: blobs.encoded(v) for k, v in shape.items()},
        "camera": _camera(*STUDIO_CAMERA),
        "cull": 1,
    }


def _open(path: Path, params: ViewParams):
    """(store, synthesis asked for, scene or None) of a store folder or an asset file."""
    if path.is_dir():
        return open_store(path), params.synthesis, None
    scene = read_asset(path, angles=False)
    check_asset(scene, path)
    for name in ("normals", "tangents"):
        if getattr(scene, name) is None:
            raise MeshError(str(path), f"has no {name}: the viewer's frame needs them", field=name)
    return open_store(scene.material.store), scene.material.synthesis, scene


def write_viewer(
    source: str | Path, out: str | Path, params: ViewParams, progress: ProgressFn | None = None
) -> dict:
    """Write the viewer page of a store (folder) or an asset (USD file) to ``out``, atomically.

    Returns
    -------
    dict : ``out``, ``bytes``, ``conditions_held`` of ``conditions_total``,
        ``light_directions_dropped``, ``shapes``, ``seconds``

    Raises
    ------
    InputError : a store without analysis or synthesis, an asset whose store is
        missing, a budget smaller than one light direction. Nothing is written then.
    """
    start = time.perf_counter()
    source, out = Path(source), Path(out)
    store, synthesis, scene = _open(source, params)
    data = viewer_data(store, synthesis, params.budget, params.map_size, scene, progress)
    blobs = _Blobs()
    arrays = {k: blobs.encoded(v) for k, v in data.arrays.items()}
    shapes = {name: _studio(shape(), blobs) for name, shape in STUDIO_SHAPES.items()}
    lights = [dict(STUDIO_LIGHT)]
    if scene is not None:
        mesh = {k: blobs.encoded(v) for k, v in geometry.mesh(scene).items()}
        shapes["mesh"] = {**mesh, "camera": asset_camera(scene), "cull": int(scene.cull)}
        lights = light_parameters(scene, store.shape[2])
    doc = {
        "meta": data.meta,
        "arrays": arrays,
        "shapes": shapes,
        "lights": lights,
        "initial_shape": "mesh" if scene is not None else "sphere",
    }
    folder = resources.files("hdt_pipeline.viewer")
    html = (
        folder.joinpath("viewer.html")
        .read_text()
        .format(
            title=source.name,
            width=params.width,
            height=params.height,
            data=json.dumps(doc, separators=(",", ":")).replace("</", "<\\/"),
            script=folder.joinpath("viewer.js").read_text(),
        )
    )
    with atomic.writing(out) as tmp, tmp.open("wb") as f:
        blobs.write(f, html)
    return {
        "source": str(source),
        "out": str(out),
        "bytes": out.stat().st_size,
        "conditions_held": data.meta["conditions_held"],
        "conditions_total": data.meta["conditions_total"],
        "budget": data.meta["budget"],
        "light_directions_dropped": len(data.meta["dropped_light_directions"]),
        "shapes": sorted(shapes),
        "seconds": round(time.perf_counter() - start, 4),
    }
