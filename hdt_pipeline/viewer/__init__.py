"""The browser viewer: ``hdt view STORE_OR_ASSET --out view.html`` (:func:`write_viewer`).

One self-contained page (:mod:`.page`) drawing the measured BTF on a sphere, a
plane and an asset's mesh in WebGL2, per pixel as ``hdt_btf.osl`` and ``hdt
render --interp barycentric --angles pixel`` do, from the portable package's
arrays (:mod:`.data`). :mod:`.chromium` drives headless Chromium over the
DevTools protocol for the tests and the benchmark.
"""

from .. import lazy

#: public name -> the submodule defining it (imported on first use: :mod:`hdt_pipeline.lazy`)
_EXPORTS = {"ViewParams": "params", "write_viewer": "page"}
__all__ = sorted(_EXPORTS)
lazy.exports(__name__, _EXPORTS)
