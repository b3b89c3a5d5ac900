"""Ingest stage: captures (manifest or Bonn-named folder) into an ``.hdt`` store.

Public API: :func:`ingest` with :class:`IngestParams`, and :func:`input_digests`
(the provenance hashes an ingest would record, for the pipeline runner).
"""

from .params import IngestParams
from .stage import ingest, input_digests

__all__ = ["IngestParams", "ingest", "input_digests"]
