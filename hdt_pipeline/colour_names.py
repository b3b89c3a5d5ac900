"""The colour names the toolkit defaults to: the OCIO config, the working space, the
display and view, and the encodings the procedural capture writes.

Plain strings (no OCIO here): parameter dataclasses take their defaults from this
module without loading PyOpenColorIO; :mod:`hdt_pipeline.colour` resolves them.
"""

DEFAULT_CONFIG = "ocio://cg-config-v4.0.0_aces-v2.0_ocio-v2.5"
DEFAULT_WORKING = "ACEScg"
DEFAULT_DISPLAY = "sRGB - Display"
DEFAULT_VIEW = "ACES 2.0 - SDR 100 nits (Rec.709)"
#: The colour spaces the procedural capture writes (linear EXR, sRGB-encoded PNG).
LINEAR_REC709 = "Linear Rec.709 (sRGB)"
SRGB_REC709 = "sRGB Encoded Rec.709 (sRGB)"
