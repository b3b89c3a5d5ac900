"""The hdt USD asset: its contract (:mod:`.contract`: prim paths, primvar names, the
``HdtMaterialAPI`` tokens), the one :class:`Camera` and :class:`Light` type
(:mod:`.scene`), the one writer (:mod:`.writer`), the one reader (:mod:`.reader`)
and the description both baking and rendering read (:mod:`.description`).
"""

from .description import DirectionAngles, Material, Scene, corner_scene
from .reader import read_asset
from .scene import Camera, Light, look_at
from .writer import AssetGeometry, MaterialInfo, relative_asset_path, write_asset

__all__ = [
    "AssetGeometry",
    "Camera",
    "DirectionAngles",
    "Light",
    "Material",
    "MaterialInfo",
    "Scene",
    "corner_scene",
    "look_at",
    "read_asset",
    "relative_asset_path",
    "write_asset",
]
