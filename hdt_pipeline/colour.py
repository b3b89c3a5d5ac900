"""Colour management with PyOpenColorIO: one explicit config, never ``$OCIO``.

The default config is the built-in ``cg-config-v4.0.0_aces-v2.0_ocio-v2.5``,
which both PyOpenColorIO and the OCIO embedded in OpenImageIO load (see
DESIGN.md, "Pitfalls"). All conversions go through PyOpenColorIO CPU
processors on C-contiguous float32 pixels (``PackedImageDesc``, in place).
"""

from __future__ import annotations

import difflib
from functools import cache
from pathlib import Path

import numpy as np
import PyOpenColorIO as ocio

from .colour_names import DEFAULT_CONFIG, DEFAULT_DISPLAY, DEFAULT_VIEW
from .errors import InputError


@cache
def load_config(config: str = DEFAULT_CONFIG) -> ocio.Config:
    """An OCIO config from a built-in URI (``ocio://...``) or a file path.

    Raises
    ------
    InputError : the config cannot be found or parsed.
    """
    if not config.startswith("ocio://") and not Path(config).is_file():
        raise InputError(config, "OCIO config file not found", field="ocio_config")
    try:
        return ocio.Config.CreateFromFile(config)
    except ocio.Exception as exc:
        raise InputError(config, f"cannot load OCIO config: {exc}", field="ocio_config") from None


def colorspace_names(config: str = DEFAULT_CONFIG) -> list[str]:
    """Names and aliases of every colour space in the config."""
    cfg = load_config(config)
    out = []
    for cs in cfg.getColorSpaces():
        out.append(cs.getName())
        out.extend(cs.getAliases())
    return out


def canonical_colorspace(name: str, config: str = DEFAULT_CONFIG, where: str | None = None) -> str:
    """The config's canonical name for ``name`` (a name or an alias).

    Raises
    ------
    InputError : unknown name; the message lists the closest valid names.
    """
    cs = load_config(config).getColorSpace(name)
    if cs is None:
        close = difflib.get_close_matches(name, colorspace_names(config), n=3, cutoff=0.4)
        hint = f"; closest: {', '.join(repr(c) for c in close)}" if close else ""
        raise InputError(where, f"unknown colour space {name!r}{hint}", field="colorspace")
    return cs.getName()


@cache
def interop_id(name: str, config: str = DEFAULT_CONFIG) -> str:
    """The colour space's interop ID (e.g. ``lin_ap1_scene``), or "" if it has none."""
    cs = load_config(config).getColorSpace(name)
    return cs.getInteropID() if cs is not None and hasattr(cs, "getInteropID") else ""


@cache
def _cpu(config: str, src: str, dst: str) -> ocio.CPUProcessor:
    return load_config(config).getProcessor(src, dst).getDefaultCPUProcessor()


@cache
def _display_cpu(config: str, src: str, display: str, view: str) -> ocio.CPUProcessor:
    cfg = load_config(config)
    t = ocio.DisplayViewTransform(src=src, display=display, view=view)
    return cfg.getProcessor(t).getDefaultCPUProcessor()


def _apply(cpu: ocio.CPUProcessor, pixels: np.ndarray) -> np.ndarray:
    """Run a CPU processor over (..., C) pixels; C in 1..4, alpha untouched; float32 copy."""
    px = np.array(pixels, dtype=np.float32, order="C", copy=True)
    c = px.shape[-1]
    if c in (3, 4):
        flat = px.reshape(-1, c)
        desc = ocio.PackedImageDesc(flat, flat.shape[0], 1, c)
        cpu.apply(desc)
        return px
    if c == 1:  # grey: convert as neutral RGB, keep the mean (neutrals stay neutral)
        rgb = np.ascontiguousarray(np.repeat(px.reshape(-1, 1), 3, axis=1))
        cpu.apply(ocio.PackedImageDesc(rgb, rgb.shape[0], 1, 3))
        return rgb.mean(axis=1, dtype=np.float32).reshape(px.shape)
    if c == 2:  # grey + alpha
        out = _apply(cpu, px[..., :1])
        return np.concatenate([out, px[..., 1:]], axis=-1)
    raise InputError(None, f"cannot colour-convert an image with {c} channels")


def convert(pixels: np.ndarray, src: str, dst: str, config: str = DEFAULT_CONFIG) -> np.ndarray:
    """Pixels (..., C) from colour space ``src`` to ``dst``: float32, new array."""
    if src == dst:
        return np.array(pixels, dtype=np.float32, copy=True)
    return _apply(_cpu(config, src, dst), pixels)


def to_display(
    pixels: np.ndarray,
    src: str,
    display: str = DEFAULT_DISPLAY,
    view: str = DEFAULT_VIEW,
    config: str = DEFAULT_CONFIG,
) -> np.ndarray:
    """Scene-linear pixels (..., C) through a display/view transform: float32 in [0, 1]."""
    return np.clip(_apply(_display_cpu(config, src, display, view), pixels), 0.0, 1.0)


@cache
def _cpu_to_half(config: str, src: str, dst: str) -> ocio.CPUProcessor:
    return (
        load_config(config)
        .getProcessor(src, dst)
        .getOptimizedCPUProcessor(ocio.BIT_DEPTH_F32, ocio.BIT_DEPTH_F16, ocio.OPTIMIZATION_DEFAULT)
    )


def convert_to_half(
    pixels: np.ndarray, src: str, dst: str, config: str = DEFAULT_CONFIG
) -> np.ndarray:
    """(H, W, C) float32 pixels, C 3 or 4 (alpha untouched), from ``src`` to ``dst`` as float16.

    One OCIO pass that writes half floats (round to nearest even, the same bits
    as ``convert(...).astype(np.float16)``) at about a third of the cost;
    values beyond the half range become +-inf.
    """
    h, w, c = pixels.shape
    if c not in (3, 4):
        raise InputError(None, f"convert_to_half takes 3 or 4 channels, got {c}")
    px = np.ascontiguousarray(pixels, dtype=np.float32)
    out = np.empty((h, w, c), np.float16)
    dst_desc = ocio.PackedImageDesc(out, w, h, c, ocio.BIT_DEPTH_F16, 2, 2 * c, 2 * c * w)
    _cpu_to_half(config, src, dst).apply(ocio.PackedImageDesc(px, w, h, c), dst_desc)
    return out
