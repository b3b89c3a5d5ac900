"""Export: one condition of a store (captured or synthesized) out as a tagged image
(``hdt export``): :func:`export` with :class:`ExportParams` (:mod:`.params`); the stage,
its defaults by file type and the tag check in :mod:`.stage`.
"""

from .. import lazy

#: public name -> the submodule defining it (imported on first use: :mod:`hdt_pipeline.lazy`)
_EXPORTS = {
    "ExportParams": "params",
    "export": "stage",
    "find_condition": "stage",
}
__all__ = sorted(_EXPORTS)
lazy.exports(__name__, _EXPORTS)
