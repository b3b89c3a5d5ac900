"""The built-in procedural capture: a material rendered under every condition of a grid.

Public API
----------
:data:`MATERIALS`            name -> default parameters (``towel``, ``weave``, ``leather``)
:func:`render_conditions`    the oracle: images under any conditions, on or off a grid
:func:`capture`              image files + ``capture.json`` manifest (``hdt capture``),
                             with :class:`CaptureParams`
:func:`preview_sheet`        a contact sheet of materials under a few telling conditions
:func:`capture_store`        a material rendered straight into a store (no image files)
:func:`store_from_texels`    a store of texels computed elsewhere (tests, benchmarks)

Pixels are linear Rec.709 radiance under a distant light of unit irradiance at
normal incidence, so they include ``cos(theta_light)``; see :mod:`.render`.
"""

from .materials import MATERIALS, MaterialParams, Surface
from .params import FORMATS, CaptureParams
from .preview import preview_sheet
from .render import RADIANCE_CONVENTION, render_conditions
from .stores import capture_store, store_from_texels
from .writer import MANIFEST, capture, condition_filename

__all__ = [
    "FORMATS",
    "MANIFEST",
    "MATERIALS",
    "RADIANCE_CONVENTION",
    "CaptureParams",
    "MaterialParams",
    "Surface",
    "capture",
    "capture_store",
    "condition_filename",
    "preview_sheet",
    "render_conditions",
    "store_from_texels",
]
