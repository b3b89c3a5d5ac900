"""Parameters of ``hdt ingest``: one frozen dataclass, validated on creation."""

from __future__ import annotations

from ..colour_names import DEFAULT_WORKING
from ..params import MAX_SIZE, param, parameters, validate_fields
from ..store import DTYPES

#: Filters offered by ``--filter`` (OpenImageIO names). blackman-harris, the
#: default, has negligible ringing when downsizing; lanczos3 is sharper but rings.
FILTERS = ("blackman-harris", "lanczos3", "catmull-rom", "mitchell", "gaussian", "box", "triangle")
DEFAULT_FILTER = "blackman-harris"
#: How the images enter the provenance hash: "content" hashes every file's
#: bytes (CRC-32C in the decoding threads, several GB/s; ``hdt bench ingest``
#: reports its cost against a plain read loop over the same files);
#: "stat" hashes names, sizes and modification times only: cheaper, but a
#: touched or copied file then looks changed.
HASH_MODES = ("content", "stat")


@parameters
class IngestParams:
    """Parameters of :func:`~hdt_pipeline.ingest.ingest`."""

    working_space: str = param(DEFAULT_WORKING, "scene-linear OCIO colour space of the store")
    colorspace: str | None = param(
        None,
        "OCIO colour space of the images (required for a folder; overrides the manifest's "
        "capture-wide one)",
        notes="Per-image colour spaces in the manifest still win.",
    )
    ocio_config: str | None = param(
        None,
        "OCIO config URI or file (default: the manifest's, else the built-in "
        "cg-config-v4.0.0; $OCIO is never used)",
    )
    channels: str | None = param(
        None,
        "layer of multi-layer images to read (diffuse for diffuse.R, diffuse.G, diffuse.B; "
        "default: the unlayered channels, or the only layer)",
        notes="Overrides the manifest's channels. An alpha channel is dropped: it is coverage, "
        "not colour.",
        metavar="LAYER",
    )
    size: int = param(
        0,
        "resample so the longer side is N pixels (0: keep the capture's size)",
        lo=0,
        hi=MAX_SIZE,
        integer=True,
        metavar="N",
    )
    filter: str = param(DEFAULT_FILTER, "resampling filter", choices=FILTERS)
    dtype: str = param("float16", "texel type of the store", choices=DTYPES)
    threads: int = param(0, "decoding threads (0: one per core)", lo=0, hi=64, integer=True)
    hash_images: str = param(
        "content",
        "provenance hash of the images: their bytes, or names+sizes+mtimes",
        choices=HASH_MODES,
        flag="--hash",
    )

    def __post_init__(self) -> None:
        validate_fields(self)
