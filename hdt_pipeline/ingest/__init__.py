"""Ingest stage: captures (manifest or Bonn-named folder) into an ``.hdt`` store.

Public API: :func:`ingest` with :class:`IngestParams`, and :func:`input_digests`
(the provenance hashes an ingest would record, for the pipeline runner).
"""

from .. import lazy

#: public name -> the submodule defining it (imported on first use: :mod:`hdt_pipeline.lazy`)
_EXPORTS = {
    "IngestParams": "params",
    "ingest": "stage",
    "input_digests": "stage",
}
__all__ = sorted(_EXPORTS)
lazy.exports(__name__, _EXPORTS)
