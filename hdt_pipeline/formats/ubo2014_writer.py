"""Write a BTF as a UBO2014-style DFMF ``.btf`` file (what the Bonn readers load).

The source (conditions x H x W x C, the toolkit's convention: values include
cos(theta_light), so the cosine flag is 1) is factorized per channel by the
streaming randomized SVD of :mod:`.factorize` and written with colour model 0
(plain channels, ``color_model="rgb"``) or 11 (``"logluv"``: log luminance and
chroma / Y, :mod:`.color_models`; the SVD then runs on the encoded channels and
the error is measured after decoding, one more pass), no dynamic-range
reduction (an FMF1 feature, not of DFMF), half or float scalars, the
signature ``!DFMF08FCR`` and meta-data version 4, as btflib's
``write_ubo_dfmf.m`` writes. The conditions must be a full view x light
product; U's rows are written view-major (file row ``v * n_lights + l``)
whatever the source's order. btflib reads any product; ``btf.hh`` (the C++
reader ``btf-extractor`` ships) expects ``rows = n_lights ** 2``, so it loads
only files with as many views as lights (the summary says which).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from .. import atomic, grids
from ..errors import InputError, ParameterError
from . import factorize
from .color_models import COLOR_MODEL_NUMBERS, decode_logluv, encode_logluv
from .decoded_error import decoded_errors
from .ubo2014_layout import encode_dfmf_header, encode_planes_header

#: ``scalar`` argument -> (scalar size in bytes, dtype).
SCALARS = {"half": (2, np.dtype("<f2")), "float": (4, np.dtype("<f4"))}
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


def _check_params(components, max_error, max_components: int, scalar: str, color_model) -> None:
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
    if scalar not in SCALARS:
        raise ParameterError("scalar", f"expected one of {', '.join(SCALARS)}, got {scalar!r}")
    if color_model not in COLOR_MODEL_NUMBERS:
        raise ParameterError(
            "color_model",
            f"expected one of {', '.join(COLOR_MODEL_NUMBERS)}, got {color_model!r}",
            value=color_model,
        )


def _encoded(read: factorize.BlockReader) -> factorize.BlockReader:
    """``read`` with its linear RGB blocks encoded as colour model 11's channels."""

    def read_encoded(start: int, stop: int) -> np.ndarray:
        return encode_logluv(read(start, stop))

    return read_encoded


def _logluv_components(
    sk: factorize.Sketch,
    read: factorize.BlockReader,
    components,
    max_error: float | None,
    k_cap: int,
    scalar: str,
    block: int,
) -> tuple[tuple[int, ...], np.ndarray]:
    """Per-channel K and its decoded linear-RGB relative RMSE per channel, for colour model 11.

    The factors are rounded to the file's scalars first, so the errors are the file's.
    With ``max_error`` every channel gets the least K of :data:`K_LADDER` (up to
    ``k_cap``) whose decoded error meets it in every channel (the channels decode together).

    Raises
    ------
    ParameterError : ``max_error`` not reached at ``k_cap`` (field ``max_error``).
    """
    n_channels, rank = sk.s.shape
    top = int(min(k_cap, rank))
    dtype = SCALARS[scalar][1]
    u = [sk.u[c, :, :top].astype(dtype) for c in range(n_channels)]
    sxv = [(sk.vt[c, :top].T * sk.s[c, :top]).astype(dtype) for c in range(n_channels)]
    if components is not None:
        ks = (components,) * n_channels if np.isscalar(components) else tuple(components)
        candidates = [tuple(int(min(k, top)) for k in ks)]
    else:
        ladder = sorted({k for k in K_LADDER if k < top} | {top})
        candidates = [(k,) * n_channels for k in ladder]
    rel = decoded_errors(read, sk.u.shape[1], u, sxv, candidates, decode_logluv, block=block)
    if components is not None:
        return candidates[0], rel[0]
    ok = np.flatnonzero(rel.max(axis=1) <= max_error)
    if ok.size == 0:
        raise ParameterError(
            "max_error",
            f"relative RMSE {max_error:g} (decoded linear RGB, colour model logluv) not reached "
            f"with {top} components (best {rel[-1].max():.3g}); raise max_components",
            value=max_error,
        )
    return candidates[ok[0]], rel[ok[0]]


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

    The singular values are informative in DFMF (S*V holds them; btflib and
    ``btf.hh`` drop them on reading): in half files those beyond the half range
    (log-luminance channels of large textures) are written as the largest half.

    Raises
    ------
    InputError : a factor value beyond the ``scalar`` range (nothing is left on disk).
    """
    size, dtype = SCALARS[scalar]
    n = views.shape[0] * lights.shape[0]
    planes = []
    for c, (sv, u, sxv) in enumerate(factors):
        k = sv.shape[0]
        if u.shape != (n, k) or sxv.shape != (height * width, k):
            raise InputError(
                str(target),
                f"channel {channel_names[c]}: U {u.shape} and S*V {sxv.shape}; "
                f"expected {(n, k)} and {(height * width, k)}",
                field="factors",
            )
        sv = np.minimum(sv, np.finfo(dtype).max)
        arrays = [np.asarray(a).astype(dtype) for a in (sv, u, sxv)]
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise InputError(
                str(target),
                f"channel {channel_names[c]} has factor values beyond the {scalar} range; "
                "write float scalars",
                field="scalar",
            )
        planes.append((encode_planes_header(size, k, n, height * width), arrays))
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
    target = Path(target)
    with atomic.writing(target) as tmp, open(tmp, "wb") as f:
        f.write(header)
        for head, arrays in planes:
            f.write(head)
            for a in arrays:
                f.write(np.ascontiguousarray(a).tobytes())
    return target.stat().st_size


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
    channel_names: tuple[str, ...] | None = None,
    xml: str = "",
    oversample: int = 10,
    power_iterations: int = 0,
    seed: int = 0,
    memory_bytes: int = 64 << 20,
    progress: factorize.Progress | None = None,
) -> dict:
    """Factorize ``source`` and write it as a DFMF ``.btf`` file, atomically.

    Parameters
    ----------
    target : the ``.btf`` file
    source : (n, H, W, C) float32 array-like (sliced ``source[a:b]``, e.g. a zarr
        array) or a callable ``source(start, stop) -> (stop - start, H, W, C)``;
        values in the colour space the file should hold, cosine included
    conditions : (n, 4) float radians, row i the condition of source row i
    components : K for every channel (int) or per channel (tuple); or
    max_error : the largest relative RMSE ``||A - A_K|| / ||A||`` per channel,
        K chosen per channel (at most ``max_components``)
    scalar : "half" or "float"
    color_model : "rgb" (colour model 0; the error is exact from the singular values)
        or "logluv" (11, 3 channels; ``max_error`` then holds for the decoded linear
        values, K from :data:`K_LADDER`, measured in one more pass over the source)
    xml : the meta data's XML (e.g. :func:`~.ubo2014_layout.colorspace_xml`)
    oversample, power_iterations, seed : randomized SVD (sketch size K + oversample;
        2 + 2 * power_iterations passes over the source)
    memory_bytes : budget of one block of source conditions

    Returns
    -------
    dict : path, n_conditions, views, lights, height, width, channels, scalar,
        color_model, components (per channel), rel_error (per channel, of the
        decoded values against the source),
        passes, bytes, btf_hh_loadable (as many views as lights: ``btf.hh`` needs it).

    Raises
    ------
    ParameterError : bad components / max_error / scalar, or max_error not reached.
    InputError : conditions not a full product, a source block of the wrong shape,
        non-finite values, values beyond the half range. Nothing is left on disk.
    """
    _check_params(components, max_error, max_components, scalar, color_model)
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
    k_cap = (
        max(components)
        if components is not None and not np.isscalar(components)
        else (components if components is not None else max_components)
    )
    block = max(1, min(n, memory_bytes // max(1, p * n_channels * 4)))
    read = _block_reader(source, (n, height, width, n_channels))
    sk = factorize.sketch(
        read if color_model == "rgb" else _encoded(read),
        n,
        p,
        n_channels,
        int(k_cap) + oversample,
        power_iterations=power_iterations,
        seed=seed,
        block=block,
        progress=progress,
    )
    if color_model == "rgb":
        ks = factorize.choose_components(sk, components, max_error)
        rel = [float(sk.relative_errors()[c, k - 1]) for c, k in enumerate(ks)]
    else:
        ks, rel_k = _logluv_components(sk, read, components, max_error, int(k_cap), scalar, block)
        rel = [float(r) for r in rel_k]
    target = Path(target)
    write_factors(
        target,
        truncated_factors(sk, ks, file_row),
        views=views,
        lights=lights,
        height=height,
        width=width,
        channel_names=names,
        scalar=scalar,
        color_model=color_model,
        xml=xml,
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
        "components": list(ks),
        "rel_error": rel,
        "passes": sk.passes + int(color_model != "rgb"),
        "bytes": target.stat().st_size,
        # btf.hh (btf-extractor's C++ reader) takes rows = lights^2 and refuses other files
        "btf_hh_loadable": bool(views.shape[0] == lights.shape[0]),
    }
