"""The baked preview texture on disk: a tiled, mip-mapped, tagged half-float EXR."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from .. import atomic
from ..asset import MaterialInfo, relative_asset_path
from ..colour import interop_id
from ..errors import ImageError


def write_texture(path: str | Path, pixels: np.ndarray, colorspace: str) -> Path:
    """Write a baked texture as a tiled, mip-mapped half-float EXR (OIIO make_texture).

    Tagged with ``colorspace`` (and its interop ID); written through a
    temporary sibling; a fixed DateTime keeps the bytes reproducible.

    Raises
    ------
    ImageError : OIIO cannot write the file.
    """
    path = Path(path)
    px = np.ascontiguousarray(pixels, dtype=np.float32)
    h, w, c = px.shape
    spec = oiio.ImageSpec(w, h, c, oiio.FLOAT)
    config = oiio.ImageSpec()
    config.format = oiio.HALF
    for s in (spec, config):
        s.attribute("oiio:ColorSpace", colorspace)
        iid = interop_id(colorspace)
        if iid:
            s.attribute("colorInteropID", iid)
        s.attribute("DateTime", "2000:01:01 00:00:00")
    config.attribute("compression", "zip")
    config.attribute("maketx:filtername", "box")
    buf = oiio.ImageBuf(spec)
    buf.set_pixels(oiio.ROI(), px)
    with atomic.writing(path) as tmp:
        if not oiio.ImageBufAlgo.make_texture(oiio.MakeTxTexture, buf, str(tmp), config):
            raise ImageError(str(path), f"cannot write texture: {oiio.geterror().strip()}")
    return path


def material_info(
    out_path: Path,
    store_path: str | Path,
    synthesis: str,
    tile_size: float,
    working: str,
    texture_path: Path,
    bake_info: dict,
) -> MaterialInfo:
    """The :class:`~hdt_pipeline.asset.MaterialInfo` of an asset written to ``out_path``:
    the store and the baked texture relative to its folder, the baked st rectangle."""
    return MaterialInfo(
        store=relative_asset_path(Path(store_path), out_path.parent),
        synthesis=synthesis,
        tile_size=tile_size,
        working_colorspace=working,
        texture=relative_asset_path(texture_path, out_path.parent),
        st_lo=tuple(bake_info["st_lo"]),
        st_hi=tuple(bake_info["st_hi"]),
    )
