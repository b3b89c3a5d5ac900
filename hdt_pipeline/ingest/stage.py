"""Ingest: calibrated captures in any OCIO colour space into an ``.hdt`` store.

Per image, in worker threads: decode (OpenImageIO) -> check its size and
channels against the first image's -> NaN/Inf check -> convert from its
declared colour space to the working space (PyOpenColorIO) -> multiply by its
exposure -> resample (``--size``) -> check that the store's dtype holds it.
Two shortcuts give the same bits for a float16 store when there is no exposure
or resampling: half files are decoded as half and converted by
:mod:`.halfpath` (no conversion at all in the same space, one numba pass for a
matrix), and other 3- or 4-channel images by one OCIO pass that writes half
floats (:func:`colour.convert_to_half`). A value out of the half range sends
the image down the general path, which names it.

Workers take batches of consecutive images (:data:`MAX_BATCH`) and lay each
batch out tile by tile for the store, noting the empty tiles
(:func:`store.tile_block`), while it is in their cache; the main thread passes
them in the capture's order to a temporary store, whose shards it encodes
itself (``StoreWriter(encode_shards=True)``), renamed into place only when
every image passed. On a Dask engine a task is one shard: it decodes the
shard's images and writes the shard's file into the temporary store itself
(:class:`_ShardTask`), and the client, given back only the checksums and
digests, records them and commits, as the local path does: the same bytes.
Memory stays bounded, whatever the number of images: at most 64 MB of
decoded images in flight (:data:`WINDOW_BYTES`) plus two shards' worth held
by the store writer (the one filling, the one being written); a Dask worker
holds one shard's tiles per thread (128 conditions). Each
decode stays in its worker thread (:func:`.stream.one_oiio_thread`):
OpenImageIO's own pool split every small file over threads that the workers
already keep busy, and its hand-offs cost a quarter of the ingest's CPU (``hdt
bench ingest``, 2 cores, quiet: 13.6 -> 9.9 CPU s, ratio 0.60 -> 0.82; with a
busy loop on one core 0.63 either way).
"""

from __future__ import annotations

import dataclasses
import hashlib
import threading
import time
from pathlib import Path

import numpy as np

from ..colour import convert, convert_to_half
from ..colour_names import DEFAULT_CONFIG
from ..compute import current
from ..errors import ImageError
from ..params import as_dict
from ..progress import ProgressFn, report
from ..store import SHARD_CONDITIONS, ShardFiles, StoreWriter, Tiles, tile_block
from .containers import Images
from .halfpath import half_ops, half_to_half, is_matrix, wants_kernels
from .manifest import Capture, Entry, load_capture
from .params import IngestParams
from .resample import resample, target_shape
from .stream import default_threads, one_oiio_thread, ordered_map
from .validate import Plan, check_decoded, check_shape, check_storable, header, plan

#: Decoded images in flight: enough (by bytes, as float32) that the decoding
#: threads keep working while the main thread flushes a store shard.
WINDOW_BYTES = 64 * 1024 * 1024
#: A worker task decodes a batch of consecutive images (at most MAX_BATCH and,
#: as float32, BATCH_BYTES), which cuts the per-image cost of the thread pool.
MAX_BATCH = 16
BATCH_BYTES = 4 * 1024 * 1024
#: Progress callbacks per ingest, at most (about).
PROGRESS_UPDATES = 200


@dataclasses.dataclass(frozen=True)
class _Job:
    """What a worker needs to turn a batch of entries into stored texels."""

    plan: Plan
    shape: tuple[int, int]
    params: IngestParams
    tile: tuple[int, int]
    images: Images
    half_kernels: bool  # the half fast path by numba's kernels (halfpath.half_ops)

    def __call__(self, batch: tuple[int, tuple[Entry, ...]]) -> tuple[Tiles, list[str]]:
        """Texels of entries start..start+k laid out for the store (:func:`store.tile_block`
        of (k, H', W', C) in its dtype, with the store's inner ``tile``) and their digests."""
        start, entries = batch
        block = np.empty((len(entries), *self.shape, self.plan.shape[2]), self.params.dtype)
        digests = []
        for j, entry in enumerate(entries):
            digests.append(self.images.digest(entry, self.params.hash_images))
            self._texels(start + j, entry, block[j])
        return tile_block(block, self.tile, self.params.dtype), digests

    def _texels(self, i: int, entry: Entry, out: np.ndarray) -> None:
        """Decode, check and convert entry i into ``out`` (H', W', C) of the store's dtype."""
        direct = self._direct(entry)
        try:
            pixels = self.images.pixels(entry, keep_half=direct)
        except ImageError as exc:
            # an unreadable header is the file's problem, else the pixels'
            info = header(entry, self.images)
            if isinstance(info, ImageError):
                raise info from None
            file, where = entry.located("pixels")
            raise ImageError(file, exc.problem, field=where) from None
        check_shape(entry, pixels.shape, self.plan)
        if self.plan.selects:
            pixels = np.ascontiguousarray(pixels[:, :, list(self.plan.read_channels)])
        src, dst, config = self.plan.colorspaces[i], self.plan.working, self.plan.config
        if pixels.dtype == np.float16:
            if half_to_half(pixels, config, src, dst, out, half_ops(self.half_kernels)):
                return
            pixels = pixels.astype(np.float32)
        check_decoded(entry, pixels)
        if direct and pixels.shape[2] in (3, 4):
            half = convert_to_half(pixels, src, dst, config)
            if np.isfinite(half).all():
                out[...] = half
                return
        pixels = convert(pixels, src, dst, config)
        if entry.exposure != 1.0:
            pixels *= np.float32(entry.exposure)
        pixels = resample(pixels, self.shape, self.params.filter)
        check_storable(entry, pixels, self.params.dtype)
        out[...] = pixels

    def _direct(self, entry: Entry) -> bool:
        """True when the float16 store values need no float32 step (no exposure, resampling)."""
        return (
            self.params.dtype == "float16"
            and entry.exposure == 1.0
            and self.shape == self.plan.shape[:2]
        )


@dataclasses.dataclass(frozen=True)
class _ShardTask:
    """A Dask task's work: decode one shard's images and write the shard's file itself.

    It names the capture, not open files: the worker opens the capture's
    :class:`Images` once (per process, cached), decodes with one OpenImageIO
    thread in batches of ``batch`` images (:class:`_Job`), and writes the
    shard into the temporary store (:class:`~hdt_pipeline.store.ShardFiles`);
    only the shard's checksum and the images' digests return to the client.
    """

    capture: Capture
    plan: Plan
    shape: tuple[int, int]
    params: IngestParams
    files: ShardFiles
    resampled: bool
    batch: int
    half_kernels: bool

    def __call__(self, item: tuple[int, tuple[Entry, ...]]) -> tuple[str | None, list[str]]:
        """Shard ``shard``'s entries (its conditions, in order) -> (its checksum, their digests)."""
        shard, entries = item
        images = _worker_images(
            self.capture, self.shape if self.resampled else None, self.params.filter
        )
        job = _Job(
            self.plan, self.shape, self.params, self.files.chunks[1:3], images, self.half_kernels
        )
        start, parts, digests = shard * SHARD_CONDITIONS, [], []
        with one_oiio_thread():
            for a in range(0, len(entries), self.batch):
                tiles, batch_digests = job((start + a, entries[a : a + self.batch]))
                parts.append(tiles)
                digests += batch_digests
        return self.files.write(shard, parts), digests


#: The captures a worker process holds open: (source, resampled shape, filter) -> Images.
_OPEN: dict[tuple, Images] = {}
_OPEN_LOCK = threading.Lock()
#: Most captures a worker keeps open (the oldest is closed).
_OPEN_MAX = 4


def _worker_images(capture: Capture, shape: tuple[int, int] | None, filter_name: str) -> Images:
    """The capture's :class:`Images` in this process (factors resampled to ``shape`` if given)."""
    key = (str(capture.source), capture.digest, shape, filter_name)
    with _OPEN_LOCK:
        if key not in _OPEN:
            images = Images(capture)
            if shape is not None:
                images.resample_factors(shape, filter_name)
            if len(_OPEN) >= _OPEN_MAX:
                _OPEN.pop(next(iter(_OPEN))).close()
            _OPEN[key] = images
        return _OPEN[key]


def _progress(progress: ProgressFn | None, capture: Capture, before: int, done: int) -> None:
    """Report ``done`` images if going from ``before`` crossed a :data:`PROGRESS_UPDATES` step."""
    n = len(capture.entries)
    step = max(1, n // PROGRESS_UPDATES)
    if done // step != before // step or done == n:
        report(progress, done, n, capture.entries[done - 1].name)


def combine_digests(capture: Capture, digests: list[str]) -> str:
    """One sha256 over the entries' file names and digests, in ingest order."""
    h = hashlib.sha256()
    for e, d in zip(capture.entries, digests, strict=True):
        h.update(f"{e.name}\0{d}\n".encode())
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
    capture = load_capture(source, params.colorspace, params.channels)
    with Images(capture) as images:
        digests = list(
            ordered_map(
                lambda e: images.digest(e, params.hash_images),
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
    capture = load_capture(source, params.colorspace, params.channels)
    with Images(capture) as images:
        return _ingest(capture, images, out, params, progress, t0)


def _ingest(
    capture: Capture,
    images: Images,
    out: str | Path,
    params: IngestParams,
    progress: ProgressFn | None,
    t0: float,
) -> dict:
    config = _config(capture, params)
    threads = params.threads or default_threads()
    checked = plan(capture, config, params.working_space, images)
    h, w, c = checked.shape
    oh, ow = target_shape(h, w, params.size)
    n = len(capture.entries)
    if (
        (oh, ow) != (h, w)
        and all(is_matrix(config, cs, checked.working) for cs in set(checked.colorspaces))
        and images.resample_factors((oh, ow), params.filter)
    ):
        checked = dataclasses.replace(checked, shape=(oh, ow, c))  # conditions come resampled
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
            "file_channels": checked.file_channels,
            "exposures": sorted({e.exposure for e in capture.entries}),
            "ignored_files": len(capture.ignored),
            **({"layer": capture.layer} if capture.layer else {}),
            **(
                {"alpha": f"channel {checked.alpha!r} dropped: alpha is coverage, not colour"}
                if checked.alpha
                else {}
            ),
        },
        "provenance": {
            "stage": "ingest",
            "params": as_dict(params),
            "inputs": {"manifest": capture.digest},
        },
    }
    resampled = checked.shape[:2] != (h, w)
    t_checked = time.perf_counter()
    image_bytes = oh * ow * c * 4
    size = max(1, min(MAX_BATCH, BATCH_BYTES // image_bytes))
    batches = [(s, capture.entries[s : s + size]) for s in range(0, n, size)]
    engine = current(threads)
    kernels = wants_kernels(n * h * w * c)
    window = max(2 * engine.workers, WINDOW_BYTES // (size * image_bytes))
    digests: list[str] = []
    with (
        StoreWriter(out, checked.conditions, (oh, ow, c), attrs, params.dtype, True) as writer,
        one_oiio_thread(),
    ):
        if engine.local:
            job = _Job(checked, (oh, ow), params, writer.chunks[1:3], images, kernels)
            for tiles, batch_digests in engine.map(job, batches, window):
                writer.write_tiles(len(digests), tiles)
                digests += batch_digests
                _progress(progress, capture, len(digests) - len(batch_digests), len(digests))
        else:
            files = writer.shard_files()
            task = _ShardTask(capture, checked, (oh, ow), params, files, resampled, size, kernels)
            shards = [
                (i, capture.entries[s : s + SHARD_CONDITIONS])
                for i, s in enumerate(range(0, n, SHARD_CONDITIONS))
            ]
            for shard, (checksum, shard_digests) in enumerate(engine.map(task, shards)):
                writer.shard_written(shard, checksum)
                digests += shard_digests
                _progress(progress, capture, len(digests) - len(shard_digests), len(digests))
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
        "scheduler": engine.name,
        "seconds": round(seconds, 3),
        "check_seconds": round(t_checked - t0, 3),
        "images_per_s": round(n / seconds, 1) if seconds > 0 else None,
    }
