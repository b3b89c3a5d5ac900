"""The pixel types of image files, by name (no OpenImageIO here: parameter choices).

:mod:`hdt_pipeline.images` maps each to its OpenImageIO type.
"""

#: File pixel types, as ``images.write_image`` and ``--bit-depth`` name them.
PIXEL_TYPES = ("half", "float", "uint8", "uint16")
