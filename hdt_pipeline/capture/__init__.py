"""The built-in procedural capture: a material rendered under every condition of a grid.

Public API
----------
:data:`MATERIALS`            name -> default parameters (``towel``, ``weave``, ``leather``,
                             ``lacquer``)
:func:`render_conditions`    the oracle: images under any conditions, on or off a grid
:func:`capture`              image files + ``capture.json`` manifest (``hdt capture``),
                             with :class:`CaptureParams`
:func:`preview_sheet`        a contact sheet of materials under a few telling conditions
:func:`capture_store`        a material rendered straight into a store (no image files)
:func:`store_from_texels`    a store of texels computed elsewhere (tests, benchmarks)

Pixels are linear Rec.709 radiance under a distant light of unit irradiance at
normal incidence, so they include ``cos(theta_light)``; see :mod:`.render`.
"""

from .. import lazy

#: public name -> the submodule defining it (imported on first use: :mod:`hdt_pipeline.lazy`)
_EXPORTS = {
    "MATERIALS": "materials",
    "MaterialParams": "materials",
    "Surface": "materials",
    "FORMATS": "params",
    "CaptureParams": "params",
    "preview_sheet": "preview",
    "RADIANCE_CONVENTION": "render",
    "render_conditions": "render",
    "capture_store": "stores",
    "store_from_texels": "stores",
    "MANIFEST": "writer",
    "capture": "writer",
    "condition_filename": "writer",
}
__all__ = sorted(_EXPORTS)
lazy.exports(__name__, _EXPORTS)
