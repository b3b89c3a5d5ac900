"""Stores written straight from texels, without image files: for tests and benchmarks.

:func:`store_from_texels` writes a store of texels a caller computed (any
colour space, on a named grid or on arbitrary conditions);
:func:`capture_store` renders a procedural material into a store, streaming
the batches of :func:`~.render.iter_render`, so that grids of any size fit in
memory. Both write the same root attributes (``schemas/store.schema.json``):

``grid``        the grid name (omitted for arbitrary conditions)
``colorspace``  ``config`` :data:`~hdt_pipeline.colour_names.DEFAULT_CONFIG`; ``input`` and
                ``working`` the texels' colour space (no conversion is done)
``source``      ``kind`` ("procedural" or "texels", or the caller's), what the caller
                adds, then ``images``, ``size`` [H, W] and ``channels``, as ingest writes them
``provenance``  ``stage`` "capture", the parameters, no inputs

A real capture goes through image files and ``hdt ingest`` instead.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..colour_names import DEFAULT_CONFIG, LINEAR_REC709
from ..errors import StoreError
from ..grids import grid
from ..progress import ProgressFn
from ..store import StoreWriter
from .render import iter_render


def _attrs(
    grid_name: str | None, colorspace: str, source: dict[str, Any], shape: tuple, params: dict
) -> dict[str, Any]:
    """Root attributes of a store of ``source``'s (n, H, W, C) texels in ``colorspace``."""
    n, h, w, c = shape
    attrs = {
        "colorspace": {"config": DEFAULT_CONFIG, "input": [colorspace], "working": colorspace},
        "source": {**source, "images": n, "size": [h, w], "channels": c},
        "provenance": {"stage": "capture", "params": params, "inputs": {}},
    }
    if grid_name is not None:
        attrs["grid"] = grid_name
    return attrs


def store_from_texels(
    out: str | Path,
    conditions: np.ndarray | str,
    texels: np.ndarray,
    *,
    colorspace: str = LINEAR_REC709,
    source: dict[str, Any] | None = None,
    dtype: str = "float16",
) -> Path:
    """Write ``texels`` as the store ``out`` (replacing one there, atomically).

    Parameters
    ----------
    out : target ``STORE.hdt``
    conditions : (n, 4) float radians ``(theta_view, phi_view, theta_light, phi_light)``,
        or the name of a grid (:func:`~hdt_pipeline.grids.grid`; recorded as ``grid``)
    texels : (n, H, W, C) float, C in 1..4, one image per condition, in ``colorspace``
    colorspace : OCIO colour space of the texels (input and working space of the store)
    source : what the texels are, recorded in ``source`` (default ``{"kind": "texels"}``)
    dtype : "float16" or "float32", the store's texel type

    Returns
    -------
    Path of the committed store.

    Raises
    ------
    StoreError : texels not (n, H, W, C) for the n conditions.
    """
    grid_name = conditions if isinstance(conditions, str) else None
    cond = grid(conditions).conditions if grid_name is not None else conditions
    texels = np.asarray(texels)
    if texels.ndim != 4 or texels.shape[0] != len(cond):
        raise StoreError(
            str(out),
            f"texels must be ({len(cond)}, H, W, C), one image per condition; got {texels.shape}",
        )
    attrs = _attrs(
        grid_name, colorspace, {"kind": "texels", **(source or {})}, texels.shape, {"dtype": dtype}
    )
    with StoreWriter(out, cond, texels.shape[1:], attrs, dtype=dtype) as writer:
        writer.write(0, texels)
        writer.commit()
    return Path(out)


def capture_store(
    out: str | Path,
    material: str,
    grid_name: str,
    size: int,
    *,
    seed: int = 0,
    dtype: str = "float16",
    progress: ProgressFn | None = None,
) -> Path:
    """Render ``material`` under every condition of a named grid into the store ``out``.

    The texels are those of :func:`~hdt_pipeline.capture.render_conditions` on
    the grid's conditions (linear Rec.709 radiance), rendered a batch at a time.

    Parameters
    ----------
    out : target ``STORE.hdt`` (replaced atomically)
    material : a name of :data:`~hdt_pipeline.capture.MATERIALS`
    grid_name : a named grid (every one is ordered view by view, as the batches are)
    size : int in [8, 1024], image width = height in pixels
    seed : int >= 0, varies the random details of the pattern
    dtype : "float16" or "float32", the store's texel type
    progress : optional callback ``(done, total, message)``

    Returns
    -------
    Path of the committed store.
    """
    g = grid(grid_name)
    params = {"material": material, "grid": grid_name, "size": size, "seed": seed, "dtype": dtype}
    source = {"kind": "procedural", "material": material, "seed": seed}
    attrs = _attrs(grid_name, LINEAR_REC709, source, (g.n, size, size, 3), params)
    with StoreWriter(out, g.conditions, (size, size, 3), attrs, dtype=dtype) as writer:
        for index, images in iter_render(material, g, size, seed, progress):
            writer.write(int(index[0]), images)
        writer.commit()
    return Path(out)
