"""Readers and writers of the measured-BTF formats of the Bonn BTF database.

``bonn_zip``
    UBO2003 / ATRIUM zip archives (one JPEG or Radiance HDR image per condition),
    listed, checked and decoded member by member without unpacking.
``ubo2014_layout``
    The byte layout of the Bonn ``.btf`` factorized files (DFMF, FMF0, FMF1):
    header parsing into a :class:`~.ubo2014_layout.BtfHeader` and header encoding.
``ubo2014_reader``
    A lazy, memory-mapped reader: one condition, a block of conditions or a
    block of texels across conditions, in the toolkit's angle convention.
``factorize``
    A streaming randomized SVD (conditions x texels, per channel, two passes).
``ubo2014_writer``
    Writes a store-like source as a DFMF or FMF1 file the Bonn readers load
    (FMF1 optionally with the dynamic-range reduction).
"""
