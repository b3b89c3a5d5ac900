"""``bake_asset``: ``hdt bake`` on an asset file (its camera, lights, store and synthesis)."""

from __future__ import annotations

import time
from pathlib import Path

from .. import __version__
from ..asset import read_asset
from ..errors import ParameterError
from ..images import write_image
from ..progress import ProgressFn
from ..store import open_source
from .bake import bake_texture
from .params import BakeParams

#: scene-linear formats the bake is written in, with their pixel types
FORMATS = {".exr": "half", ".tif": "float", ".tiff": "float"}
#: a fixed DateTime: OIIO would stamp the clock, and the same bake must give the same bytes
METADATA = {"DateTime": "2000:01:01 00:00:00", "Software": f"hdt_pipeline {__version__} bake"}


def bake_asset(
    asset_path: str | Path,
    params: BakeParams,
    out_path: str | Path,
    progress: ProgressFn | None = None,
) -> dict:
    """Bake what the asset's camera (at ``params.time``) and lights see into ``out_path``.

    Parameters
    ----------
    asset_path : an asset written by :func:`~.map.map_mesh`
    params : :class:`~.params.BakeParams` (size, camera time)
    out_path : the texture to write (.exr, .tif)

    The image (.exr half or .tif float, scene-linear) is tagged with the store's
    working colour space and written atomically.

    Returns
    -------
    dict : ``asset``, ``texture``, ``store``, ``synthesis``, ``colorspace``, the bake info,
    and ``seconds`` per step (``read``: the asset and the store, ``bake``, ``write``).
    """
    suffix = Path(out_path).suffix.lower()
    if suffix not in FORMATS:
        raise ParameterError("out", f"expected one of {', '.join(FORMATS)}, got {out_path}")
    t0 = time.perf_counter()
    scene = read_asset(asset_path, params.time)
    material = scene.material
    store = open_source(material.store)
    t1 = time.perf_counter()
    pixels, info = bake_texture(scene, store, params.size, progress=progress)
    t2 = time.perf_counter()
    write_image(out_path, pixels, material.working_colorspace, FORMATS[suffix], attributes=METADATA)
    steps = {"read": t1 - t0, "bake": t2 - t1, "write": time.perf_counter() - t2}
    return {
        "asset": str(asset_path),
        "texture": str(out_path),
        "store": str(material.store),
        "synthesis": material.synthesis,
        "colorspace": material.working_colorspace,
        **info,
        "seconds": {k: round(v, 4) for k, v in steps.items()},
    }
