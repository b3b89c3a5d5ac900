"""Checks of a capture before and while it is ingested.

:func:`plan` runs every check that needs no pixel data (angles, duplicate
conditions, colour-space names, each file's header: present, readable, same
size and channel count) and collects all problems; the first is raised with a
count of the others, before anything is written. :func:`check_decoded` and
:func:`check_storable` check pixels while they stream into the temporary store,
so a failure there aborts and removes it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..colour import canonical_colorspace, load_config
from ..errors import ImageError, InputError, ParameterError
from ..grids import grid_from_conditions
from ..images import ImageInfo, read_info
from .manifest import ANGLE_KEYS, OPTION, Capture, Entry
from .stream import ordered_map

#: Largest finite half float, and the smallest magnitude that rounds to inf.
FLOAT16_MAX = 65504.0
FLOAT16_OVERFLOW = 65520.0
MAX_CHANNELS = 4


@dataclasses.dataclass(frozen=True)
class Plan:
    """What the checks established about a capture.

    Attributes
    ----------
    conditions : (n, 4) float64 radians, phi wrapped into [0, 2 pi), in entry order
    shape : (H, W, C) of every input image
    colorspaces : (n,) canonical OCIO name of each entry's encoding
    working : canonical name of the working space
    config : the OCIO config used
    """

    conditions: np.ndarray
    shape: tuple[int, int, int]
    colorspaces: tuple[str, ...]
    working: str
    config: str


def _at(capture: Capture, entry: Entry, field: str) -> tuple[str, str]:
    """(file, field) naming where an entry's declaration lives, for messages."""
    if capture.kind == "manifest":
        return str(capture.source), f"{entry.where}.{field}"
    return str(entry.file), field


def _value_problems(capture: Capture) -> list[InputError]:
    """Angles out of range and exposures that are not finite (the schema allows NaN)."""
    out = []
    for e in capture.entries:
        if not math.isfinite(e.exposure):
            file, field = _at(capture, e, "exposure")
            out.append(
                InputError(file, f"expected a finite exposure, got {e.exposure!r}", field=field)
            )
        for key, value in zip(ANGLE_KEYS, e.angles_deg, strict=True):
            file, field = _at(capture, e, key)
            if not math.isfinite(value):
                out.append(InputError(file, f"expected a finite angle, got {value!r}", field=field))
            elif key.startswith("theta") and not 0.0 <= value < 90.0:
                out.append(
                    InputError(
                        file, f"theta must be in [0, 90) degrees, got {value:g}", field=field
                    )
                )
    return out


def wrapped_conditions(capture: Capture) -> np.ndarray:
    """(n, 4) float64 radians of the entries, phi wrapped into [0, 2 pi) (and 0 at the pole)."""
    deg = np.array([e.angles_deg for e in capture.entries], dtype=np.float64).reshape(-1, 4)
    return grid_from_conditions(np.radians(deg)).conditions


def _duplicate_problems(capture: Capture, conditions: np.ndarray) -> list[InputError]:
    g = grid_from_conditions(conditions)
    first: dict[tuple[int, int], int] = {}
    out = []
    for i, key in enumerate(zip(g.view_index.tolist(), g.light_index.tolist(), strict=True)):
        if key in first:
            e, other = capture.entries[i], capture.entries[first[key]]
            angles = ", ".join(f"{a:g}" for a in e.angles_deg)
            file, field = _at(capture, e, "file")
            other_name = other.where if capture.kind == "manifest" else other.file.name
            out.append(
                InputError(
                    file,
                    f"duplicate condition ({angles} deg) also given by {other_name}",
                    field=field if capture.kind == "manifest" else "condition",
                )
            )
        else:
            first[key] = i
    return out


def _colour_problems(
    capture: Capture, config: str, working: str
) -> tuple[list[InputError], str, tuple[str, ...]]:
    """Problems, the canonical working space and each entry's canonical colour space."""
    cfg = load_config(config)
    problems: list[InputError] = []
    try:
        working_name = canonical_colorspace(working, config, where="--working-space")
        encoding = cfg.getColorSpace(working_name).getEncoding()
        if encoding not in ("", "scene-linear"):
            problems.append(
                ParameterError(
                    "--working-space",
                    f"{working_name!r} is not scene-linear (encoding {encoding!r})",
                )
            )
    except InputError as exc:
        problems.append(exc)
        working_name = working
    canonical: dict[str, str] = {}
    for e in capture.entries:
        if e.colorspace in canonical:
            continue
        if e.colorspace_from == OPTION:
            file, field = OPTION, None
        else:
            file, field = str(capture.source), e.colorspace_from
        try:
            canonical[e.colorspace] = canonical_colorspace(e.colorspace, config, where=file)
        except InputError as exc:
            problems.append(InputError(file, exc.problem, field=field))
            canonical[e.colorspace] = e.colorspace
    return problems, working_name, tuple(canonical[e.colorspace] for e in capture.entries)


def _header(entry: Entry) -> ImageInfo | InputError:
    try:
        return read_info(entry.file)
    except ImageError as exc:
        return ImageError(exc.file, exc.problem, field="file")


def _file_problems(
    capture: Capture, threads: int
) -> tuple[list[InputError], tuple[int, int, int] | None]:
    problems: list[InputError] = []
    ref: ImageInfo | None = None
    for e, info in zip(
        capture.entries, ordered_map(_header, capture.entries, threads), strict=True
    ):
        if isinstance(info, InputError):
            if capture.kind == "manifest" and info.problem == "file not found":
                info = ImageError(
                    info.file,
                    f"file not found (listed in {capture.source.name} as {e.where})",
                    field="file",
                )
            problems.append(info)
            continue
        if not 1 <= info.channels <= MAX_CHANNELS:
            problems.append(
                ImageError(
                    info.path,
                    f"expected 1 to {MAX_CHANNELS} channels, got {info.channels}",
                    field="channels",
                )
            )
            continue
        if ref is None:
            ref = info
        elif (info.width, info.height) != (ref.width, ref.height):
            problems.append(
                ImageError(
                    info.path,
                    f"size {info.width}x{info.height} differs from {ref.width}x{ref.height}"
                    f" of {ref.path}",
                    field="size",
                )
            )
        elif info.channels != ref.channels:
            problems.append(
                ImageError(
                    info.path,
                    f"{info.channels} channels differ from {ref.channels} of {ref.path}",
                    field="channels",
                )
            )
    shape = None if ref is None else (ref.height, ref.width, ref.channels)
    return problems, shape


def raise_first(problems: list[InputError]) -> None:
    """Raise the first problem, its message counting the others; nothing if the list is empty."""
    if not problems:
        return
    first = problems[0]
    more = len(problems) - 1
    suffix = f" (and {more} more problem{'s' if more > 1 else ''})" if more else ""
    raise type(first)(first.file, first.problem + suffix, field=first.field, value=first.value)


def plan(capture: Capture, config: str, working: str, threads: int) -> Plan:
    """Run every check that needs no pixels; raise the first problem found.

    Parameters
    ----------
    capture : the parsed source
    config : OCIO config (URI or file)
    working : working colour space name (or alias)
    threads : threads reading the image headers

    Raises
    ------
    InputError (or a subclass) : the first problem, its message saying how many others there are.
    """
    problems = _value_problems(capture)
    conditions = wrapped_conditions(capture)
    if not problems:
        problems += _duplicate_problems(capture, conditions)
    colour, working_name, colorspaces = _colour_problems(capture, config, working)
    problems += colour
    files, shape = _file_problems(capture, threads)
    problems += files
    raise_first(problems)
    assert shape is not None  # every entry has a readable header once no problem was found
    return Plan(
        conditions=conditions,
        shape=shape,
        colorspaces=colorspaces,
        working=working_name,
        config=config,
    )


def check_decoded(entry: Entry, pixels: np.ndarray) -> None:
    """Raise :class:`ImageError` if decoded pixels hold NaN or Inf."""
    bad = ~np.isfinite(pixels)
    if bad.any():
        y, x, c = (int(v) for v in np.argwhere(bad)[0])
        raise ImageError(
            str(entry.file),
            f"{int(bad.sum())} NaN/Inf value(s), first at row {y}, column {x}, channel {c}",
            field="pixels",
        )


def check_storable(entry: Entry, pixels: np.ndarray, dtype: str) -> None:
    """Raise :class:`ImageError` if working-space pixels do not fit the store's dtype."""
    if dtype != "float16":
        check_decoded(entry, pixels)
        return
    peak = float(np.max(np.abs(pixels))) if pixels.size else 0.0
    if not peak < FLOAT16_OVERFLOW:
        raise ImageError(
            str(entry.file),
            f"value {peak:g} after colour conversion and exposure {entry.exposure:g} exceeds"
            f" the float16 store's range (max {FLOAT16_MAX:g}); use --dtype float32 or lower"
            " the exposure",
            field="pixels",
        )
