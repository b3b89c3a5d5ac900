"""The ``.hdt`` store: a zarr 3 directory group holding a measured BTF and what
the stages derive from it.

Layout
------
``STORE.hdt/``
    ``zarr.json``          root group; attributes validated by ``schemas/store.schema.json``
    ``texels``             ``[n_conditions, H, W, C]`` float16 (default) or float32,
                           scene-linear in the working colour space, row 0 = top row
    ``conditions``         ``[n_conditions, 4]`` float64 radians
                           ``(theta_view, phi_view, theta_light, phi_light)``
    ``analysis/``          written by ``hdt analyze``
    ``synthesis/NAME/``    written by ``hdt synthesize``

The names (:mod:`.layout` for the root arrays and chunking, :mod:`.groups` for
the groups and their shared arrays) are spelled once, there.

Chunking
--------
``texels`` is sharded: each shard file holds ``SHARD_CONDITIONS`` (128) whole
conditions, split into inner chunks of ``(16, 64, 64, C)`` (smaller equal
tiles for odd sizes: :func:`.layout.inner_tile`). One condition then reads the
64 x 64 tiles of its 16-condition inner chunks (a few ms at 128 px) and a
block of texels across all conditions reads one inner chunk per 16
conditions, never a whole image; a store of 16,129 conditions is 127 files.
``hdt bench store`` compares this layout with the alternatives in one run (see
BENCHMARKS.md). :class:`StoreWriter` (:mod:`.writer`) has shards written by a
background thread while the caller decodes the next ones (double buffering),
either by zarr's codec pipeline or, with ``encode_shards=True`` (ingest), by
the private shard encoder (:mod:`._shards`): byte for byte zarr's file, from
conditions already laid out tile by tile (:func:`tile_block`, done by the
thread that decoded them) and kept uncopied, written past the page cache
(O_DIRECT where available). No compression: half floats of measured data
barely compress and decoding would cost more than the I/O it saves.
:func:`read_conditions` reads the shard files back through their index with
the private decoder (:func:`._shards.read_shard_rows`), 4-7x faster than
zarr's partial shard reads for scattered conditions.

Precision
---------
numba cannot take float16 arrays, so every reader (:mod:`.reader`) returns
float32: the store keeps half floats on disk (half the bytes; bit-exact for
half EXR captures) and decodes per chunk with numpy on read.

Other sources
-------------
Readers of texels (render, bake, tile gather) take any :class:`TexelSource`
(:mod:`.source`): a store, or a UBO2014 ``.btf`` read in place
(:func:`open_source`).

Atomicity
---------
Every write goes to a hidden temporary sibling (:mod:`hdt_pipeline.atomic`)
which is renamed into place when complete; a previous version is moved aside
first and deleted after. A process killed at any point leaves the previous
valid version or none (plus a hidden temporary that the next write removes),
never half of one.

Integrity
---------
Each group records a CRC-32C of every file its arrays own in its
``checksums`` attribute. Every read verifies (:mod:`._integrity`): a texel
shard is checked the first time an opened :class:`Store` touches any byte of
it (a whole-shard read on the bytes read; a partial read checks the whole file
first, streaming it, so it costs one read of each shard touched), the
``conditions`` array when the store is opened, and a group's arrays when
:func:`read_group` reads them. A mismatch raises :class:`StoreError` naming the
file, before any stage computes on it. :func:`check_store` (``hdt check``)
verifies every file of the store at once and lists all findings.
"""

from .. import lazy

#: public name -> the submodule defining it (imported on first use: :mod:`hdt_pipeline.lazy`)
_EXPORTS = {
    "groups": "groups",
    "Tiles": "_shards",
    "tile_block": "_shards",
    "Finding": "check",
    "check_store": "check",
    "has_group": "groups",
    "list_groups": "groups",
    "read_group": "groups",
    "write_group": "groups",
    "DTYPES": "layout",
    "FORMAT": "layout",
    "INNER_CONDITIONS": "layout",
    "INNER_TILE": "layout",
    "SHARD_CONDITIONS": "layout",
    "Store": "reader",
    "iter_conditions": "reader",
    "open_store": "reader",
    "read_block": "reader",
    "read_conditions": "reader",
    "ShardFiles": "writer",
    "StoreWriter": "writer",
    "BtfSource": "source",
    "TexelSource": "source",
    "open_source": "source",
}
__all__ = sorted(_EXPORTS)
lazy.exports(__name__, _EXPORTS)
