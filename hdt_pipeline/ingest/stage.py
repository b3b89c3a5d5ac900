"""Ingest: calibrated captures in any OCIO colour space into an ``.hdt`` store.

Per image, in worker threads: decode (OpenImageIO, float32) -> NaN/Inf check
-> convert from its declared colour space to the working space (PyOpenColorIO)
-> multiply by its exposure -> resample (``--size``) -> check that the store's
dtype holds it. When nothing but the conversion is needed and the store is
float16 (the common case), one OCIO pass writes the half floats directly
(:func:`colour.convert_to_half`, the same bits at a third of the cost); a value
it overflows sends the image down the general path, which names it.

The main thread writes the images in the capture's order into a temporary
store that is renamed into place only when every image passed. Memory stays
bounded, whatever the number of images: at most 64 MB of decoded images in
flight (:data:`WINDOW_BYTES`) plus the store writer's one-shard buffer. The
cast to the store's dtype happens in the workers, so the main thread only
copies and writes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import time
from pathlib import Path

import numpy as np

from ..colour import DEFAULT_CONFIG, DEFAULT_WORKING, convert, convert_to_half
from ..errors import ImageError
from ..hashing import file_checksum
from ..images import read_image
from ..params import as_dict, check_choice, check_range
from ..progress import ProgressFn, report
from ..store import DTYPES, StoreWriter
from .manifest import Capture, Entry, load_capture
from .resample import DEFAULT_FILTER, FILTERS, resample, target_shape
from .stream import default_threads, ordered_map
from .validate import Plan, check_decoded, check_storable, plan

#: How the images enter the provenance hash: "content" hashes every file's
#: bytes (CRC-32C in the decoding threads, several GB/s; ``hdt bench ingest``
#: reports its cost against a plain read loop over the same files);
#: "stat" hashes names, sizes and modification times only: cheaper, but a
#: touched or copied file then looks changed.
HASH_MODES = ("content", "stat")
MAX_SIZE = 16384
#: Decoded images in flight: enough (by bytes, at most MAX_WINDOW) that the
#: decoding threads keep working while the main thread flushes a store shard.
WINDOW_BYTES = 64 * 1024 * 1024
MAX_WINDOW = 256
#: Progress callbacks per ingest, at most (about).
PROGRESS_UPDATES = 200


@dataclasses.dataclass(frozen=True)
class IngestParams:
    """Parameters of :func:`ingest`.

    Attributes
    ----------
    working_space : OCIO colour space of the store, scene-linear (default "ACEScg")
    colorspace : capture-wide colour space of the images; overrides the
        manifest's top-level one (per-image ones still win); required for a
        folder of Bonn-named images (default None)
    ocio_config : OCIO config URI or file (default None: the manifest's
        ``ocio_config``, else ``colour.DEFAULT_CONFIG``; never ``$OCIO``)
    size : 0 keeps the capture's resolution; N in [1, 16384] scales the longer
        side to N (default 0)
    filter : resampling filter, one of ``resample.FILTERS`` (default "blackman-harris")
    dtype : "float16" (default) or "float32" texels
    threads : decoding threads, 0 = one per core (default 0), at most 64
    hash_images : "content" (default) or "stat", see :data:`HASH_MODES`
    """

    working_space: str = DEFAULT_WORKING
    colorspace: str | None = None
    ocio_config: str | None = None
    size: int = 0
    filter: str = DEFAULT_FILTER
    dtype: str = "float16"
    threads: int = 0
    hash_images: str = "content"

    def __post_init__(self) -> None:
        check_range("size", self.size, 0, MAX_SIZE, integer=True)
        check_choice("filter", self.filter, FILTERS)
        check_choice("dtype", self.dtype, DTYPES)
        check_range("threads", self.threads, 0, 64, integer=True)
        check_choice("hash_images", self.hash_images, HASH_MODES)


@dataclasses.dataclass(frozen=True)
class _Job:
    """What a worker needs to turn one entry into stored texels."""

    plan: Plan
    shape: tuple[int, int]
    params: IngestParams

    def __call__(self, item: tuple[int, Entry]) -> tuple[np.ndarray, str]:
        i, entry = item
        digest = image_digest(entry.file, self.params.hash_images)
        try:
            pixels = read_image(entry.file)
        except ImageError as exc:
            raise ImageError(exc.file, exc.problem, field="pixels") from None
        check_decoded(entry, pixels)
        src, dst, config = self.plan.colorspaces[i], self.plan.working, self.plan.config
        if self._direct(entry, pixels):
            half = convert_to_half(pixels, src, dst, config)
            if np.isfinite(half).all():
                return half, digest
        pixels = convert(pixels, src, dst, config)
        if entry.exposure != 1.0:
            pixels *= np.float32(entry.exposure)
        pixels = resample(pixels, self.shape, self.params.filter)
        check_storable(entry, pixels, self.params.dtype)
        return pixels.astype(self.params.dtype, copy=False), digest

    def _direct(self, entry: Entry, pixels: np.ndarray) -> bool:
        """True when one OCIO pass can write the store's float16 values directly."""
        return (
            self.params.dtype == "float16"
            and entry.exposure == 1.0
            and pixels.shape[:2] == self.shape
            and pixels.shape[2] in (3, 4)
        )


def image_digest(path: Path, mode: str) -> str:
    """CRC-32C of a file's bytes ("content") or sha256 of its size and mtime ("stat")."""
    if mode == "content":
        return file_checksum(path)
    st = os.stat(path)
    return hashlib.sha256(f"{st.st_size}:{st.st_mtime_ns}".encode()).hexdigest()


def combine_digests(capture: Capture, digests: list[str]) -> str:
    """One sha256 over the entries' file names and digests, in ingest order."""
    h = hashlib.sha256()
    for e, d in zip(capture.entries, digests, strict=True):
        h.update(f"{e.file.name}\0{d}\n".encode())
    return h.hexdigest()


def _config(capture: Capture, params: IngestParams) -> str:
    return params.ocio_config or capture.ocio_config or DEFAULT_CONFIG


def input_digests(source: str | Path, params: IngestParams | None = None) -> dict[str, str]:
    """The ``provenance.inputs`` an ingest of ``source`` would record, without ingesting.

    The pipeline runner compares them with a store's to decide whether to rerun.

    Returns
    -------
    {"manifest": sha256, "images": sha256}
    """
    params = params or IngestParams()
    capture = load_capture(source, params.colorspace)
    digests = list(
        ordered_map(
            lambda e: image_digest(e.file, params.hash_images),
            capture.entries,
            params.threads or default_threads(),
        )
    )
    return {"manifest": capture.digest, "images": combine_digests(capture, digests)}


def ingest(
    source: str | Path,
    out: str | Path,
    params: IngestParams | None = None,
    progress: ProgressFn | None = None,
) -> dict:
    """Ingest a capture (``capture.json`` or a folder of Bonn-named images) into a store.

    Parameters
    ----------
    source : manifest file, or folder (holding ``capture.json`` or Bonn-named images)
    out : the ``STORE.hdt`` to write (replaced atomically if it exists)
    params : :class:`IngestParams`
    progress : called as ``progress(done, total, message)`` per image

    Returns
    -------
    JSON-ready summary: store, conditions, shape, dtype, colour spaces, timings.

    Raises
    ------
    InputError (or a subclass) : any problem of the source; nothing is left on disk.
    """
    params = params or IngestParams()
    t0 = time.perf_counter()
    capture = load_capture(source, params.colorspace)
    config = _config(capture, params)
    threads = params.threads or default_threads()
    checked = plan(capture, config, params.working_space, threads)
    h, w, c = checked.shape
    oh, ow = target_shape(h, w, params.size)
    n = len(capture.entries)
    attrs = {
        "grid": capture.grid or "manifest",
        "colorspace": {
            "config": config,
            "input": sorted(set(checked.colorspaces)),
            "working": checked.working,
        },
        "source": {
            "kind": capture.kind,
            "name": capture.source.name,
            "material": capture.material,
            "images": n,
            "size": [h, w],
            "channels": c,
            "exposures": sorted({e.exposure for e in capture.entries}),
            "ignored_files": len(capture.ignored),
        },
        "provenance": {
            "stage": "ingest",
            "params": as_dict(params),
            "inputs": {"manifest": capture.digest},
        },
    }
    t_checked = time.perf_counter()
    job = _Job(plan=checked, shape=(oh, ow), params=params)
    digests: list[str] = []
    step = max(1, n // PROGRESS_UPDATES)
    with StoreWriter(out, checked.conditions, (oh, ow, c), attrs, params.dtype) as writer:
        window = max(2 * threads, min(MAX_WINDOW, WINDOW_BYTES // (oh * ow * c * 4)))
        results = ordered_map(job, enumerate(capture.entries), threads, window)
        for i, (pixels, digest) in enumerate(results):
            writer.write(i, pixels[None])
            digests.append(digest)
            if (i + 1) % step == 0 or i + 1 == n:
                report(progress, i + 1, n, capture.entries[i].file.name)
        writer.attrs["provenance"]["inputs"]["images"] = combine_digests(capture, digests)
        store = writer.commit()
    seconds = time.perf_counter() - t0
    return {
        "store": str(store.path),
        "conditions": store.n,
        "shape": list(store.shape),
        "dtype": store.dtype,
        "grid": attrs["grid"],
        "source": attrs["source"],
        "colorspace": attrs["colorspace"],
        "threads": threads,
        "seconds": round(seconds, 3),
        "check_seconds": round(t_checked - t0, 3),
        "images_per_s": round(n / seconds, 1) if seconds > 0 else None,
    }
