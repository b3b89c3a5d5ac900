"""Mapping: mesh cleanup, UV unwrap, tangent frames, per-vertex BTF angles, the USD asset.

Public entry points: :func:`map_mesh` with :class:`MapParams` (``hdt map``),
:func:`bake_asset` with :class:`BakeParams` (``hdt bake``) and
:func:`package_asset` (``hdt package``).
"""

from .bake_asset import bake_asset
from .map import map_mesh
from .package import package_asset
from .params import BakeParams, MapParams

__all__ = ["BakeParams", "MapParams", "bake_asset", "map_mesh", "package_asset"]
