"""Mapping: mesh cleanup, UV unwrap, tangent frames, per-vertex BTF angles, the USD asset.

Public entry points: :func:`map_mesh` with :class:`MapParams` (``hdt map``),
:func:`bake_asset` with :class:`BakeParams` (``hdt bake``) and
:func:`package_asset` (``hdt package``).
"""

from .. import lazy

#: public name -> the submodule defining it (imported on first use: :mod:`hdt_pipeline.lazy`)
_EXPORTS = {
    "BakeParams": "params",
    "MapParams": "params",
    "bake_asset": "bake_asset",
    "map_mesh": "map",
    "package_asset": "package",
}
__all__ = sorted(_EXPORTS)
lazy.exports(__name__, _EXPORTS)
