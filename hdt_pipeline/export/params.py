"""Parameters of ``hdt export``: one frozen dataclass, validated on creation."""

from __future__ import annotations

import math

from ..errors import ParameterError
from ..params import check_range, param, parameters, validate_fields
from ..pixel_types import PIXEL_TYPES


@parameters
class ExportParams:
    """Parameters of :func:`~.stage.export`; the defaults by file type: :mod:`.stage`."""

    condition: int | tuple[float, float, float, float] = param(
        help="condition index, or theta_v,phi_v,theta_l,phi_l in degrees (exact match)",
        cli=False,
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
