"""Write a BTF as a UBO2014-style ``.btf`` file (what the Bonn readers load).

The source (conditions x H x W x C, the toolkit's convention: values include
cos(theta_light), so the cosine flag is 1) is factorized by the streaming
randomized SVD of :mod:`.factorize` and written in one of two layouts:

- ``layout="dfmf"`` (default): one factorization per channel, signature
  ``!DFMF08FCR``, as btflib's ``write_ubo_dfmf.m`` writes; colour model 0
  (plain channels, ``color_model="rgb"``) or 11 (``"logluv"``: log luminance and
  chroma / Y, :mod:`.color_models`; the SVD then runs on the encoded channels and
  the error is measured after decoding, one more pass).
- ``layout="fmf"``: one factorization of the (conditions x channels) x texels
  matrix (U's row ``condition * n_channels + c``, one S*V for every channel),
  signature ``!FMF12FCER``, FMF header version 2, as ``write_ubo_fmf.m`` writes;
  colour model 0 only (FMF has no colour-model field), and the only layout with
  the dynamic-range reduction (``dynamic_range="log"``: the SVD runs on
  ``log(x + 1e-5)``, the file's flag is 1 and readers decode ``exp(.) - 1e-5``).
  The per-channel error is measured after decoding in one more pass (the
  singular values give only the error of all channels together).

Half or float scalars, meta-data version 4. The conditions must be a full
view x light product; U's rows are written view-major (file row
``v * n_lights + l``) whatever the source's order. btflib reads any product;
``btf.hh`` (the C++ reader ``btf-extractor`` ships) expects ``rows = n_lights ** 2``
(times the channels in FMF), so it loads only files with as many views as lights
(the summary says which).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from .. import atomic, grids
from ..errors import InputError, ParameterError
from . import factorize
from .color_models import (
    COLOR_MODEL_NUMBERS,
    decode_logluv,
    encode_logluv,
    reduce_dynamic_range,
    restore_dynamic_range,
)
from .decoded_error import decoded_errors
from .ubo2014_layout import encode_dfmf_header, encode_fmf_header, encode_planes_header

#: ``scalar`` argument -> (scalar size in bytes, dtype).
SCALARS = {"half": (2, np.dtype("<f2")), "float": (4, np.dtype("<f4"))}
#: File layouts: one factorization per channel, or one for all channels (FMF1).
LAYOUTS = ("dfmf", "fmf")
#: ``dynamic_range`` argument: the values as they are, or FMF1's ``log(x + 1e-5)``.
DYNAMIC_RANGES = ("linear", "log")
#: K tried with ``max_error`` through a non-linear colour model (and ``max_components``).
K_LADDER = (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512, 768, 1024)


def product_layout(conditions: np.ndarray, where: str = "conditions"):
    """Views, lights and each condition's file row, for conditions forming a full product.

    Parameters
    ----------
    conditions : (n, 4) float radians, any order

    Returns
    -------
    views : (n_views, 2) float64, lights : (n_lights, 2) float64 (theta, phi)
    file_row : (n,) int64, ``view * n_lights + light`` of each condition

    Raises
    ------
    InputError : some view x light pair is missing or repeated.
    """
    g = grids.grid_from_conditions(np.asarray(conditions, dtype=np.float64))
    n_views, n_lights = g.views.shape[0], g.lights.shape[0]
    file_row = g.view_index * n_lights + g.light_index
    if g.n != n_views * n_lights or np.unique(file_row).size != g.n:
        raise InputError(
            where,
            f"{g.n} conditions on {n_views} views x {n_lights} lights: the .btf layout needs "
            "every view x light pair exactly once",
            field="conditions",
        )
    return g.views, g.lights, file_row


def _block_reader(source, shape: tuple[int, int, int, int]) -> factorize.BlockReader:
    """A callable ``read(start, stop)`` over a callable or an array-like source, shape-checked."""
    fetch: Callable[[int, int], np.ndarray] = (
        source if callable(source) else (lambda start, stop: source[start:stop])
    )

    def read(start: int, stop: int) -> np.ndarray:
        a = np.asarray(fetch(start, stop), dtype=np.float32)
        if a.shape != (stop - start, *shape[1:]):
            raise InputError(
                "source",
                f"block {start}:{stop} has shape {a.shape}; expected {(stop - start, *shape[1:])}",
                field="texels",
            )
        if not np.all(np.isfinite(a)):
            raise InputError(
                "source", f"non-finite values in conditions {start}:{stop}", field="texels"
            )
        return a

    return read


def _check_params(
    components, max_error, max_components: int, scalar: str, color_model, layout, dynamic_range
) -> None:
    if (components is None) == (max_error is None):
        raise ParameterError("components", "give exactly one of components and max_error")
    if components is not None:
        ks = (components,) if np.isscalar(components) else tuple(components)
        if not ks or any(int(k) < 1 for k in ks):
            raise ParameterError(
                "components", f"expected >= 1, got {components!r}", value=components
            )
    if max_error is not None and not 0.0 < max_error < 1.0:
        raise ParameterError("max_error", f"expected in (0, 1), got {max_error!r}", value=max_error)
    if max_components < 1:
        raise ParameterError("max_components", f"expected >= 1, got {max_components}")
    for name, value, allowed in (
        ("scalar", scalar, SCALARS),
        ("color_model", color_model, COLOR_MODEL_NUMBERS),
        ("layout", layout, LAYOUTS),
        ("dynamic_range", dynamic_range, DYNAMIC_RANGES),
    ):
        if value not in allowed:
            raise ParameterError(
                name, f"expected one of {', '.join(allowed)}, got {value!r}", value=value
            )
    if layout == "dfmf" and dynamic_range != "linear":
        raise ParameterError(
            "dynamic_range",
            "the DFMF layout has no dynamic-range field; the reduction needs layout fmf",
            value=dynamic_range,
        )
    if layout == "fmf" and color_model != "rgb":
        raise ParameterError(
            "color_model", "the FMF layout has no colour-model field: rgb only", value=color_model
        )
    if layout == "fmf" and components is not None and not np.isscalar(components):
        raise ParameterError(
            "components",
            "the FMF layout shares one factorization, so one K for every channel",
            value=components,
        )


def _encoded(read: factorize.BlockReader, encode) -> factorize.BlockReader:
    """``read`` with its linear blocks passed through ``encode`` (a colour model or the log)."""

    def read_encoded(start: int, stop: int) -> np.ndarray:
        return encode(read(start, stop))

    return read_encoded


def fmf_rows(read: factorize.BlockReader, n_channels: int) -> factorize.BlockReader:
    """``read`` as one channel of ``n * n_channels`` rows, row ``condition * n_channels + c``
    (the FMF matrix); every block must start and stop on a condition."""

    def read_rows(start: int, stop: int) -> np.ndarray:
        assert start % n_channels == 0 and stop % n_channels == 0
        a = read(start // n_channels, stop // n_channels)
        return np.moveaxis(a, 3, 1).reshape(stop - start, *a.shape[1:3], 1)

    return read_rows


def _measured_components(
    read: factorize.BlockReader,
    u: list[np.ndarray],
    sxv: list[np.ndarray],
    components,
    max_error: float | None,
    decode,
    what: str,
    block: int,
) -> tuple[tuple[int, ...], np.ndarray]:
    """Per-channel K and its decoded linear relative RMSE per channel, measured in one pass.

    Parameters
    ----------
    u, sxv : per channel (n, top) U in source rows and (P, top) S*V, already rounded
        to the file's scalars (so the errors are the file's)
    components : K (int) or per channel (tuple); or None with ``max_error``: every
        channel gets the least K of :data:`K_LADDER` (up to ``top``) whose decoded
        error meets it in every channel (the channels decode together)
    decode : (b, P, C) float32 factor products -> linear values

    Raises
    ------
    ParameterError : ``max_error`` not reached at ``top`` (field ``max_error``).
    """
    n_channels, top = len(u), u[0].shape[1]
    if components is not None:
        ks = (components,) * n_channels if np.isscalar(components) else tuple(components)
        candidates = [tuple(int(min(k, top)) for k in ks)]
    else:
        ladder = sorted({k for k in K_LADDER if k < top} | {top})
        candidates = [(k,) * n_channels for k in ladder]
    rel = decoded_errors(read, u[0].shape[0], u, sxv, candidates, decode, block=block)
    if components is not None:
        return candidates[0], rel[0]
    ok = np.flatnonzero(rel.max(axis=1) <= max_error)
    if ok.size == 0:
        raise ParameterError(
            "max_error",
            f"relative RMSE {max_error:g} (decoded linear values, {what}) not reached "
            f"with {top} components (best {rel[-1].max():.3g}); raise max_components",
            value=max_error,
        )
    return candidates[ok[0]], rel[ok[0]]


def _sketch_planes(
    sk: factorize.Sketch, k_cap: int, dtype: np.dtype, n_channels: int
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per channel (U (n, top), S*V (P, top)) of a sketch in the file's scalars, source rows.

    A sketch of one channel over ``n * n_channels`` rows (FMF) gives every channel
    its rows of U and the one S*V.
    """
    top = int(min(k_cap, sk.s.shape[1]))
    sxv = [(sk.vt[c, :top].T * sk.s[c, :top]).astype(dtype) for c in range(sk.s.shape[0])]
    u = [sk.u[c, :, :top].astype(dtype) for c in range(sk.s.shape[0])]
    if len(u) == n_channels:
        return u, sxv
    rows = u[0].reshape(-1, n_channels, top)
    return [rows[:, c, :] for c in range(n_channels)], sxv * n_channels


def truncated_factors(
    sk: factorize.Sketch, ks: tuple[int, ...], file_row: np.ndarray
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per channel (S, U in file rows, S*V) of a sketch cut to ``ks[c]`` components (float64)."""
    out = []
    for c, k in enumerate(ks):
        u = np.empty((file_row.size, k))
        u[file_row] = sk.u[c, :, :k]
        out.append((sk.s[c, :k], u, sk.vt[c, :k].T * sk.s[c, :k]))
    return out


def truncated_fmf_factors(
    sk: factorize.Sketch, k: int, file_row: np.ndarray, n_channels: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(S, U (n * n_channels, K) in file rows, S*V) of a one-channel FMF sketch (float64)."""
    u = np.empty((file_row.size, n_channels, k))
    u[file_row] = sk.u[0, :, :k].reshape(-1, n_channels, k)
    return sk.s[0, :k], u.reshape(-1, k), sk.vt[0, :k].T * sk.s[0, :k]


def _in_scalars(target, arrays: tuple[np.ndarray, ...], scalar: str, what: str) -> list[np.ndarray]:
    """(S, U, S*V) converted to ``scalar``; the singular values clipped to its range
    (they are informative: S*V holds them, and btflib and ``btf.hh`` drop them).

    Raises
    ------
    InputError : a U or S*V value beyond the ``scalar`` range.
    """
    dtype = SCALARS[scalar][1]
    sv, *planes = arrays
    out = [np.minimum(sv, np.finfo(dtype).max).astype(dtype)]
    out += [np.asarray(a).astype(dtype) for a in planes]
    if not all(np.all(np.isfinite(a)) for a in out):
        raise InputError(
            str(target),
            f"{what} has factor values beyond the {scalar} range; write float scalars",
            field="scalar",
        )
    return out


def _write_atomic(target: Path, header: bytes, chunks: list[bytes | np.ndarray]) -> int:
    with atomic.writing(target) as tmp, open(tmp, "wb") as f:
        f.write(header)
        for chunk in chunks:
            f.write(chunk if isinstance(chunk, bytes) else np.ascontiguousarray(chunk).tobytes())
    return target.stat().st_size


def write_factors(
    target: str | Path,
    factors: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    *,
    views: np.ndarray,
    lights: np.ndarray,
    height: int,
    width: int,
    channel_names: tuple[str, ...],
    scalar: str = "half",
    color_model: str = "rgb",
    xml: str = "",
) -> int:
    """Write per-channel factors as a DFMF ``.btf``, atomically; returns the file's bytes.

    Parameters
    ----------
    factors : per channel ``(S (K,), U (n_views * n_lights, K) in file rows,
        S*V (height * width, K))``, any float dtype (converted to ``scalar``)
    views, lights : (n, 2) (inclination, azimuth) radians
    color_model : "rgb" (model 0) or "logluv" (model 11: the factors are of
        :func:`~.color_models.encode_logluv`'s channels)

    Raises
    ------
    InputError : a factor value beyond the ``scalar`` range (nothing is left on disk).
    """
    size = SCALARS[scalar][0]
    n = views.shape[0] * lights.shape[0]
    chunks: list[bytes | np.ndarray] = []
    for c, (sv, u, sxv) in enumerate(factors):
        k = sv.shape[0]
        if u.shape != (n, k) or sxv.shape != (height * width, k):
            raise InputError(
                str(target),
                f"channel {channel_names[c]}: U {u.shape} and S*V {sxv.shape}; "
                f"expected {(n, k)} and {(height * width, k)}",
                field="factors",
            )
        chunks.append(encode_planes_header(size, k, n, height * width))
        chunks += _in_scalars(target, (sv, u, sxv), scalar, f"channel {channel_names[c]}")
    header = encode_dfmf_header(
        views=views,
        lights=lights,
        width=width,
        height=height,
        channel_names=channel_names,
        components=max(sv.shape[0] for sv, _, _ in factors),
        cosine_flag=True,
        color_model=COLOR_MODEL_NUMBERS[color_model],
        xml=xml,
        measurement_setup="hdt_pipeline",
    )
    return _write_atomic(Path(target), header, chunks)


def write_fmf_factors(
    target: str | Path,
    factors: tuple[np.ndarray, np.ndarray, np.ndarray],
    *,
    views: np.ndarray,
    lights: np.ndarray,
    height: int,
    width: int,
    channel_names: tuple[str, ...],
    scalar: str = "half",
    dynamic_range_reduction: bool = False,
    transposed: bool = False,
    xml: str = "",
) -> int:
    """Write one factorization of every channel as an FMF1 ``.btf``, atomically; returns bytes.

    Parameters
    ----------
    factors : ``(S (K,), U, S*V)``, any float dtype (converted to ``scalar``): U
        ``(n_views * n_lights * C, K)``, row ``file_row * C + c``, and S*V
        ``(height * width, K)``; or with ``transposed`` U ``(height * width * C, K)``,
        row ``texel * C + c``, and S*V ``(n_views * n_lights, K)`` (btflib's other
        orientation, which ``btf.hh`` does not load)
    dynamic_range_reduction : the factors are of ``log(x + 1e-5)``
        (:func:`~.color_models.reduce_dynamic_range`); the header's flag says so

    Raises
    ------
    InputError : planes of the wrong shape, a value beyond the ``scalar`` range
        (nothing is left on disk).
    """
    sv, u, sxv = factors
    k, c = sv.shape[0], len(channel_names)
    n, p = views.shape[0] * lights.shape[0], height * width
    rows, cols = (p * c, n) if transposed else (n * c, p)
    if u.shape != (rows, k) or sxv.shape != (cols, k):
        raise InputError(
            str(target),
            f"U {u.shape} and S*V {sxv.shape}; expected {(rows, k)} and {(cols, k)}",
            field="factors",
        )
    header = encode_fmf_header(
        components=k,
        scalar_size=SCALARS[scalar][0],
        rows=rows,
        cols=cols,
        dynamic_range_reduction=dynamic_range_reduction,
        views=views,
        lights=lights,
        width=width,
        height=height,
        channel_names=channel_names,
        cosine_flag=True,
        xml=xml,
        measurement_setup="hdt_pipeline",
    )
    return _write_atomic(Path(target), header, _in_scalars(target, factors, scalar, "the FMF"))


def write_btf(
    target: str | Path,
    source,
    conditions: np.ndarray,
    *,
    components: int | tuple[int, ...] | None = None,
    max_error: float | None = None,
    max_components: int = 64,
    scalar: str = "half",
    color_model: str = "rgb",
    layout: str | None = None,
    dynamic_range: str = "linear",
    channel_names: tuple[str, ...] | None = None,
    xml: str = "",
    oversample: int = 10,
    power_iterations: int = 1,
    seed: int = 0,
    memory_bytes: int = 64 << 20,
    progress: factorize.Progress | None = None,
) -> dict:
    """Factorize ``source`` and write it as a DFMF or FMF1 ``.btf`` file, atomically.

    Parameters
    ----------
    target : the ``.btf`` file
    source : (n, H, W, C) float32 array-like (sliced ``source[a:b]``, e.g. a zarr
        array) or a callable ``source(start, stop) -> (stop - start, H, W, C)``;
        values in the colour space the file should hold, cosine included
    conditions : (n, 4) float radians, row i the condition of source row i
    components : K for every channel (int) or per channel (tuple, DFMF); or
    max_error : the largest relative RMSE ``||A - A_K|| / ||A||`` per channel,
        K chosen per channel (at most ``max_components``)
    scalar : "half" or "float"
    color_model : "rgb" (colour model 0; in DFMF the error is exact from the
        singular values) or "logluv" (11, 3 channels, DFMF; ``max_error`` then
        holds for the decoded linear values, K from :data:`K_LADDER`, measured in
        one more pass over the source)
    layout : "dfmf" or "fmf" (the module docstring); default "fmf" with
        ``dynamic_range="log"``, else "dfmf"
    dynamic_range : "linear" or "log" (FMF1's dynamic-range reduction)
    xml : the meta data's XML (e.g. :func:`~.ubo2014_layout.colorspace_xml`)
    oversample, power_iterations, seed : randomized SVD (sketch size K + oversample;
        2 + 2 * power_iterations passes over the source)
    memory_bytes : budget of one block of source conditions

    Returns
    -------
    dict : path, n_conditions, views, lights, height, width, channels, scalar,
        color_model, layout, dynamic_range, components (per channel), rel_error
        (per channel, of the decoded values against the source), passes, bytes,
        btf_hh_loadable (as many views as lights: ``btf.hh`` needs it).

    Raises
    ------
    ParameterError : bad components / max_error / scalar / layout / dynamic range
        (or a combination the layout cannot hold), or max_error not reached.
    InputError : conditions not a full product, a source block of the wrong shape,
        non-finite values, values beyond the half range. Nothing is left on disk.
    """
    layout = layout or ("fmf" if dynamic_range == "log" else "dfmf")
    _check_params(components, max_error, max_components, scalar, color_model, layout, dynamic_range)
    views, lights, file_row = product_layout(conditions)
    n = file_row.size
    first = np.asarray(source(0, 1) if callable(source) else source[0:1], dtype=np.float32)
    if first.ndim != 4:
        raise InputError("source", f"shape {first.shape}; expected (n, H, W, C)", field="texels")
    _, height, width, n_channels = first.shape
    names = tuple(
        channel_names
        or (("R", "G", "B") if n_channels == 3 else tuple(f"C{c}" for c in range(n_channels)))
    )
    if len(names) != n_channels:
        raise ParameterError("channel_names", f"{len(names)} names for {n_channels} channels")
    if color_model == "logluv" and n_channels != 3:
        raise ParameterError(
            "color_model", f"logluv needs 3 (RGB) channels, the source has {n_channels}"
        )
    p = height * width
    k_cap = int(
        max(components)
        if components is not None and not np.isscalar(components)
        else (components if components is not None else max_components)
    )
    block = max(1, min(n, memory_bytes // max(1, p * n_channels * 4)))
    read = _block_reader(source, (n, height, width, n_channels))
    encode = {"logluv": encode_logluv, "log": reduce_dynamic_range}.get(
        color_model if layout == "dfmf" else dynamic_range
    )
    factored = read if encode is None else _encoded(read, encode)
    fmf = layout == "fmf"
    sk = factorize.sketch(
        fmf_rows(factored, n_channels) if fmf else factored,
        n * n_channels if fmf else n,
        p,
        1 if fmf else n_channels,
        k_cap + oversample,
        power_iterations=power_iterations,
        seed=seed,
        block=block * n_channels if fmf else block,
        progress=progress,
    )
    if not fmf and color_model == "rgb":
        ks = factorize.choose_components(sk, components, max_error)
        rel = [float(sk.relative_errors()[c, k - 1]) for c, k in enumerate(ks)]
    else:
        decode = {"logluv": decode_logluv, "log": restore_dynamic_range}.get(
            color_model if not fmf else dynamic_range, lambda raw: raw
        )
        what = f"layout {layout}, colour model {color_model}, dynamic range {dynamic_range}"
        u, sxv = _sketch_planes(sk, k_cap, SCALARS[scalar][1], n_channels)
        ks, rel_k = _measured_components(read, u, sxv, components, max_error, decode, what, block)
        rel = [float(r) for r in rel_k]
    target = Path(target)
    geometry = {
        "views": views,
        "lights": lights,
        "height": height,
        "width": width,
        "channel_names": names,
        "scalar": scalar,
        "xml": xml,
    }
    if fmf:
        write_fmf_factors(
            target,
            truncated_fmf_factors(sk, ks[0], file_row, n_channels),
            dynamic_range_reduction=dynamic_range == "log",
            **geometry,
        )
    else:
        write_factors(
            target, truncated_factors(sk, ks, file_row), color_model=color_model, **geometry
        )
    return {
        "path": str(target),
        "n_conditions": n,
        "views": int(views.shape[0]),
        "lights": int(lights.shape[0]),
        "height": int(height),
        "width": int(width),
        "channels": list(names),
        "scalar": scalar,
        "color_model": color_model,
        "layout": layout,
        "dynamic_range": dynamic_range,
        "components": list(ks),
        "rel_error": rel,
        "passes": sk.passes + int(fmf or color_model != "rgb"),
        "bytes": target.stat().st_size,
        # btf.hh (btf-extractor's C++ reader) takes rows = lights^2 (x channels in FMF)
        "btf_hh_loadable": bool(views.shape[0] == lights.shape[0]),
    }
