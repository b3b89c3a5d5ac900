"""Checks of a capture before and while it is ingested.

:func:`plan` runs every check that needs no image decoded (angles, duplicate
conditions, colour-space names, every file present, the first file's header)
and collects all problems; the first is raised with a count of the others,
before anything is written. Every other file is opened once, by the decoding
pass: :func:`check_shape` (same size and channel count as the first),
:func:`check_decoded` and :func:`check_storable` check it while the images
stream into the temporary store, so a failure there aborts and removes it
(nothing is left on disk either way). Reading every header in a pass of its
own cost as much as a fifth of the ingest.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..colour import canonical_colorspace, load_config
from ..errors import ImageError, InputError, ParameterError
from ..grids import grid_from_conditions
from ..images import ImageInfo, layer_channels
from .containers import Images
from .manifest import ANGLE_KEYS, OPTION, Capture, Entry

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
    reference : the image whose header gave ``shape`` (the first one)
    file_channels : channels of every input file (all layers, alpha included)
    read_channels : the file channels the store keeps, in order (the chosen layer's
        colour channels: alpha is coverage, not colour, and is dropped)
    alpha : the name of the dropped alpha channel ("" if none)
    """

    conditions: np.ndarray
    shape: tuple[int, int, int]
    colorspaces: tuple[str, ...]
    working: str
    config: str
    reference: str
    file_channels: int = 0
    read_channels: tuple[int, ...] = ()
    alpha: str = ""

    @property
    def selects(self) -> bool:
        """True when the store keeps fewer or other channels than the files hold."""
        return self.read_channels != tuple(range(self.file_channels))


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
            if not math.isfinite(value):
                problem = f"expected a finite angle, got {value!r}"
            elif key.startswith("theta") and not 0.0 <= value < 90.0:
                problem = f"theta must be in [0, 90) degrees, got {value:g}"
            else:
                continue
            file, field = _at(capture, e, key)
            out.append(InputError(file, problem, field=field))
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
                    "working_space",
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


def header(entry: Entry, images: Images) -> ImageInfo | InputError:
    """An entry's image header, or the problem of reading it (its field, else "file")."""
    try:
        return images.header(entry)
    except ImageError as exc:
        return ImageError(exc.file, exc.problem, field=exc.field or "file")
    except InputError as exc:
        return exc


def _file_problems(capture: Capture, images: Images) -> tuple[list[InputError], ImageInfo | None]:
    """Missing files (all of them), then the first file's header: the reference."""
    problems: list[InputError] = []
    for e in capture.entries if capture.kind in ("manifest", "folder") else capture.entries[:1]:
        if not e.file.is_file():
            where = f" (listed in {capture.source.name} as {e.where})"
            problems.append(
                ImageError(
                    str(e.file),
                    "file not found" + (where if capture.kind == "manifest" else ""),
                    field="file",
                )
            )
    if problems:
        return problems, None
    ref = header(capture.entries[0], images)
    if isinstance(ref, InputError):
        return [ref], None
    return [], ref


def check_shape(entry: Entry, shape: tuple[int, ...], plan: Plan) -> None:
    """Raise :class:`ImageError` unless decoded pixels of ``shape`` (H, W, C) match the plan's.

    The plan's shape is the first image's; ``shape`` is the file's, every channel.
    """
    h, w, c = shape
    ref_h, ref_w, _ = plan.shape
    ref_c = plan.file_channels
    problem = field = None
    if (w, h) != (ref_w, ref_h):
        problem, field = f"size {w}x{h} differs from {ref_w}x{ref_h} of {plan.reference}", "size"
    elif c != ref_c:
        problem, field = f"{c} channels differ from {ref_c} of {plan.reference}", "channels"
    if problem:
        file, where = entry.located(field)
        raise ImageError(file, problem, field=where)


def raise_first(problems: list[InputError]) -> None:
    """Raise the first problem, its message counting the others; nothing if the list is empty."""
    if not problems:
        return
    first = problems[0]
    more = len(problems) - 1
    suffix = f" (and {more} more problem{'s' if more > 1 else ''})" if more else ""
    first.problem += suffix  # in place: the classes' constructors differ (ParameterError)
    first.args = (str(first),)
    raise first


def _channel_plan(capture: Capture, ref: ImageInfo) -> tuple[tuple[int, ...], str]:
    """The file channels the store keeps (the chosen layer, alpha dropped) and the alpha's name.

    Raises
    ------
    ImageError : no such layer, several layers and none chosen, or not 1 to
        MAX_CHANNELS channels in the layer (alpha counted).
    """
    names = ref.channel_names or tuple(f"channel{i}" for i in range(ref.channels))
    layer = layer_channels(ref.path, names, capture.layer, field=capture.layer_from)
    if not 1 <= len(layer) <= MAX_CHANNELS:
        raise ImageError(
            ref.path, f"expected 1 to {MAX_CHANNELS} channels, got {len(layer)}", field="channels"
        )
    alpha = [
        i for i in layer if i == ref.alpha_channel or names[i].rsplit(".", 1)[-1] in ("A", "alpha")
    ]
    if alpha and len(layer) > 1:
        return tuple(i for i in layer if i != alpha[0]), names[alpha[0]]
    return layer, ""


def plan(capture: Capture, config: str, working: str, images: Images) -> Plan:
    """Run every check that needs no pixels; raise the first problem found.

    Parameters
    ----------
    capture : the parsed source
    config : OCIO config (URI or file)
    working : working colour space name (or alias)
    images : where the entries' headers are read (:class:`.containers.Images`)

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
    files, ref = _file_problems(capture, images)
    problems += files
    channels: tuple[tuple[int, ...], str] = ((), "")
    if ref is not None:
        try:
            channels = _channel_plan(capture, ref)
        except ImageError as exc:
            problems.append(exc)
    raise_first(problems)
    assert ref is not None  # the first file has a readable header once no problem was found
    read_channels, alpha = channels
    return Plan(
        conditions=conditions,
        shape=(ref.height, ref.width, len(read_channels)),
        colorspaces=colorspaces,
        working=working_name,
        config=config,
        reference=ref.path if capture.kind in ("manifest", "folder") else capture.entries[0].name,
        file_channels=ref.channels,
        read_channels=read_channels,
        alpha=alpha,
    )


def check_decoded(entry: Entry, pixels: np.ndarray) -> None:
    """Raise :class:`ImageError` if decoded pixels hold NaN or Inf."""
    bad = ~np.isfinite(pixels)
    if bad.any():
        y, x, c = (int(v) for v in np.argwhere(bad)[0])
        file, where = entry.located("pixels")
        raise ImageError(
            file,
            f"{int(bad.sum())} NaN/Inf value(s), first at row {y}, column {x}, channel {c}",
            field=where,
        )


def check_storable(entry: Entry, pixels: np.ndarray, dtype: str) -> None:
    """Raise :class:`ImageError` if working-space pixels do not fit the store's dtype."""
    if dtype != "float16":
        check_decoded(entry, pixels)
        return
    peak = float(np.max(np.abs(pixels))) if pixels.size else 0.0
    if not peak < FLOAT16_OVERFLOW:
        file, where = entry.located("pixels")
        raise ImageError(
            file,
            f"value {peak:g} after colour conversion and exposure {entry.exposure:g} exceeds"
            f" the float16 store's range (max {FLOAT16_MAX:g}); use --dtype float32 or lower"
            " the exposure",
            field=where,
        )
