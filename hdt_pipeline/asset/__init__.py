"""The hdt USD asset: its contract (:mod:`.contract`: prim paths, primvar names, the
``HdtMaterialAPI`` tokens), the one :class:`Camera` and :class:`Light` type
(:mod:`.scene`), the one writer (:mod:`.writer`), the one reader (:mod:`.reader`)
and the description both baking and rendering read (:mod:`.description`).
"""

from .. import lazy

#: public name -> the submodule defining it (imported on first use: :mod:`hdt_pipeline.lazy`)
_EXPORTS = {
    "DirectionAngles": "description",
    "Material": "description",
    "Scene": "description",
    "corner_scene": "description",
    "read_asset": "reader",
    "Camera": "scene",
    "Light": "scene",
    "look_at": "scene",
    "AssetGeometry": "writer",
    "MaterialInfo": "writer",
    "relative_asset_path": "writer",
    "write_asset": "writer",
}
__all__ = sorted(_EXPORTS)
lazy.exports(__name__, _EXPORTS)
