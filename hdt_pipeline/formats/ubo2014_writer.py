"""Write a BTF as a UBO2014-style DFMF ``.btf`` file (what the Bonn readers load).

The source (conditions x H x W x C, the toolkit's convention: values include
cos(theta_light), so the cosine flag is 1) is factorized per channel by the
streaming randomized SVD of :mod:`.factorize` and written with colour model 0
(plain channels), no dynamic-range reduction, half or float scalars, the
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
from .ubo2014_layout import encode_dfmf_header, encode_planes_header

#: ``scalar`` argument -> (scalar size in bytes, dtype).
SCALARS = {"half": (2, np.dtype("<f2")), "float": (4, np.dtype("<f4"))}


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


def _check_params(components, max_error, max_components: int, scalar: str) -> None:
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
    xml: str = "",
) -> int:
    """Write per-channel factors as a DFMF ``.btf``, atomically; returns the file's bytes.

    Parameters
    ----------
    factors : per channel ``(S (K,), U (n_views * n_lights, K) in file rows,
        S*V (height * width, K))``, any float dtype (converted to ``scalar``)
    views, lights : (n, 2) (inclination, azimuth) radians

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
    xml : the meta data's XML (e.g. :func:`~.ubo2014_layout.colorspace_xml`)
    oversample, power_iterations, seed : randomized SVD (sketch size K + oversample;
        2 + 2 * power_iterations passes over the source)
    memory_bytes : budget of one block of source conditions

    Returns
    -------
    dict : path, n_conditions, views, lights, height, width, channels, scalar,
        components (per channel), rel_error (per channel, of the factorization),
        passes, bytes, btf_hh_loadable (as many views as lights: ``btf.hh`` needs it).

    Raises
    ------
    ParameterError : bad components / max_error / scalar, or max_error not reached.
    InputError : conditions not a full product, a source block of the wrong shape,
        non-finite values, values beyond the half range. Nothing is left on disk.
    """
    _check_params(components, max_error, max_components, scalar)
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
    p = height * width
    k_cap = (
        max(components)
        if components is not None and not np.isscalar(components)
        else (components if components is not None else max_components)
    )
    block = max(1, min(n, memory_bytes // max(1, p * n_channels * 4)))
    sk = factorize.sketch(
        _block_reader(source, (n, height, width, n_channels)),
        n,
        p,
        n_channels,
        int(k_cap) + oversample,
        power_iterations=power_iterations,
        seed=seed,
        block=block,
        progress=progress,
    )
    ks = factorize.choose_components(sk, components, max_error)
    rel = sk.relative_errors()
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
        "components": list(ks),
        "rel_error": [float(rel[c, k - 1]) for c, k in enumerate(ks)],
        "passes": sk.passes,
        "bytes": target.stat().st_size,
        # btf.hh (btf-extractor's C++ reader) takes rows = lights^2 and refuses other files
        "btf_hh_loadable": bool(views.shape[0] == lights.shape[0]),
    }
