"""Parameters of ``hdt export``: one frozen dataclass, validated on creation."""

from __future__ import annotations

import math

from ..errors import ParameterError
from ..params import check_range, param, parameters, validate_fields
from ..pixel_types import PIXEL_TYPES

#: What ``hdt export`` writes: one condition as an image, or the whole BTF factorized.
FORMATS = ("image", "btf")
#: Scalar types of a factorized ``.btf``.
SCALARS = ("half", "float")
#: Colour models of a factorized ``.btf`` (UBO2014 models 0 and 11).
COLOR_MODELS = ("rgb", "logluv")
#: Layouts of a factorized ``.btf``: per-channel factorizations, or one for all (FMF1).
LAYOUTS = ("dfmf", "fmf")
#: Dynamic ranges of a factorized ``.btf``: the values, or FMF1's log(x + 1e-5).
DYNAMIC_RANGES = ("linear", "log")
#: Power iterations of the factorization by default: one reaches the optimal rank-K error
#: (Eckart-Young) to three digits on the leather and towel (BENCHMARKS.md, formats).
POWER_ITERATIONS = 1


@parameters
class ExportParams:
    """Parameters of :func:`~.stage.export`; the defaults by file type: :mod:`.stage`."""

    condition: int | tuple[float, float, float, float] | None = param(
        None,
        "condition index, or theta_v,phi_v,theta_l,phi_l in degrees (exact match); "
        "required for --format image",
        cli=False,
    )
    format: str = param(
        "image",
        "image: one condition as an image file; btf: every condition as a factorized "
        "UBO2014 .btf (randomized SVD per channel)",
        choices=FORMATS,
    )
    components: int | None = param(
        None,
        "btf: components K per channel (give this or --max-error)",
        lo=1,
        hi=4096,
        integer=True,
        metavar="K",
    )
    max_error: float | None = param(
        None,
        "btf: the largest relative RMSE per channel; K chosen per channel (up to --max-components)",
        lo=0.0,
        hi=1.0,
        lo_open=True,
        metavar="E",
    )
    max_components: int = param(
        64, "btf: most components per channel with --max-error", lo=1, hi=4096, integer=True
    )
    power_iterations: int = param(
        POWER_ITERATIONS,
        "btf: power iterations of the randomized SVD, two more passes over the store each "
        "(0 halves the passes; its factors miss the optimal rank-K error by up to 1.5x "
        "at K near 64)",
        lo=0,
        hi=8,
        integer=True,
    )
    scalar: str = param("half", "btf: scalar type of the factors", choices=SCALARS)
    color_model: str = param(
        "rgb",
        "btf: what is factorized: rgb (UBO2014 colour model 0, the linear channels) or "
        "logluv (model 11: log luminance, chroma / luminance; errors measured after "
        "decoding, one more pass)",
        choices=COLOR_MODELS,
    )
    layout: str | None = param(
        None,
        "btf: dfmf (one factorization per channel) or fmf (one for every channel, FMF1; "
        "rgb only, errors measured after decoding, one more pass); default fmf with "
        "--dynamic-range log, else dfmf",
        choices=LAYOUTS,
    )
    dynamic_range: str = param(
        "linear",
        "btf: linear (the values) or log (FMF1's dynamic-range reduction: log(x + 1e-5) is "
        "factorized, readers decode exp(.) - 1e-5; needs the fmf layout)",
        choices=DYNAMIC_RANGES,
    )
    colorspace: str | None = param(
        None,
        "OCIO colour space of the file (default: the working space for float files, "
        "sRGB Encoded Rec.709 (sRGB) for 8/16-bit files)",
    )
    synthesis: str | None = param(None, "export the tile of this synthesis (default: the exemplar)")
    bit_depth: str | None = param(
        None,
        "file pixel type (default: by extension; exr half, hdr float, png/tif uint16, jpg uint8)",
        choices=PIXEL_TYPES,
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        c = self.condition
        if self.format == "btf":
            if (self.components is None) == (self.max_error is None):
                raise ParameterError(
                    "components", "--format btf needs exactly one of --components and --max-error"
                )
            if self.layout == "dfmf" and self.dynamic_range == "log":
                raise ParameterError(
                    "dynamic_range", "the dfmf layout has no dynamic-range field: use --layout fmf"
                )
            if self.layout == "fmf" and self.color_model != "rgb":
                raise ParameterError(
                    "color_model", "the fmf layout has no colour-model field: rgb only"
                )
            extra = [
                name
                for name in ("condition", "synthesis", "colorspace", "bit_depth")
                if getattr(self, name) is not None
            ]
            if extra:
                raise ParameterError(
                    extra[0],
                    "--format btf writes every condition of the exemplar in the working space;"
                    " drop it",
                )
            return
        if self.components is not None or self.max_error is not None:
            raise ParameterError(
                "components" if self.components is not None else "max_error",
                "only for --format btf",
            )
        if self.layout is not None or self.dynamic_range != "linear":
            raise ParameterError(
                "layout" if self.layout is not None else "dynamic_range", "only for --format btf"
            )
        if self.power_iterations != POWER_ITERATIONS:
            raise ParameterError("power_iterations", "only for --format btf")
        if c is None:
            raise ParameterError("condition", "--format image needs a condition")
        if isinstance(c, int) and not isinstance(c, bool):
            check_range("condition", c, 0, integer=True)
        elif not (
            isinstance(c, tuple)
            and len(c) == 4
            and all(isinstance(v, int | float) and math.isfinite(v) for v in c)
        ):
            raise ParameterError(
                "condition",
                f"expected an index or 4 angles theta_v, phi_v, theta_l, phi_l, got {c!r}",
                value=c,
            )
