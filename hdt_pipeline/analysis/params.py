"""Parameters of ``hdt analyze``: one frozen dataclass, validated on creation."""

from __future__ import annotations

from ..errors import ParameterError
from ..params import param, parameters, validate_fields
from .registry import ANALYSIS_METHODS

#: Default kept count: half the conditions, at most this many (the paper: 127 -> 64,
#: 16,129 -> 2,048).
DEFAULT_KEEP_MAX = 2048


@parameters
class AnalysisParams:
    """Parameters of :func:`~hdt_pipeline.analysis.analyze`."""

    keep: int | None = param(
        None,
        f"conditions to keep (default: half, at most {DEFAULT_KEEP_MAX})",
        lo=1,
        integer=True,
        metavar="N",
        notes="At most the store's count. None with ``max_error`` None:\n"
        f"``min({DEFAULT_KEEP_MAX}, ceil(n / 2))``.",
    )
    max_error: float | None = param(
        None,
        "keep the fewest conditions (found) whose dropped conditions are rebuilt from the "
        "kept ones within this relative RMSE (0.05 = 5 %)",
        lo=0.0,
        lo_open=True,
        hi=1.0,
        metavar="E",
        notes="An error budget instead of a count, measured on the actual reconstruction:\n"
        "the relative RMSE ``sqrt(sum d^2 / sum x^2)`` over every dropped condition\n"
        "rebuilt from the final kept set, at full resolution, verified after the\n"
        "selection (:mod:`.budget`). The achieved figure is in the summary and the\n"
        "attributes (``budget``). Not with ``keep``.",
    )
    method: str = param("adaptive", "ranking method", choices=ANALYSIS_METHODS)
    refine: int = param(
        4,
        "sweeps of exchanges that move kept conditions to where the dropped ones are "
        "reproduced worst (adaptive, greedy; 0: the ranking's top N as is)",
        lo=0,
        hi=100,
        integer=True,
        metavar="S",
        notes="The exchange refinement of :mod:`.refine`, for the methods that refine with a\n"
        "count; 0 keeps the ranking's top N as it is (the paper's method taken\n"
        "literally). Not with ``max_error`` (the budget names the set).",
    )
    features: int = param(
        16,
        "feature components per texel (capped at kept conditions x channels and texels)",
        lo=1,
        hi=256,
        integer=True,
        metavar="K",
    )
    resolution: int | None = param(
        None,
        "rank on textures box-filtered to this many texels high (default: full)",
        lo=1,
        integer=True,
        metavar="R",
        notes="H / resolution must be an integer dividing W too.",
    )
    exact_sad: bool = param(
        False,
        "also compute the paper's exact pairwise texel SAD table (exemplars <= 64x64)",
    )
    seed: int = param(
        0, "seed of the randomized SVD and of the pairs", lo=0, hi=2**32 - 1, integer=True
    )
    pairs: int = param(
        20_000,
        "random texel pairs on which feature distances are compared with full distances",
        lo=100,
        hi=10**7,
        integer=True,
    )

    def __post_init__(self) -> None:
        if self.keep is not None and self.max_error is not None:
            raise ParameterError("keep", "give either keep or max_error, not both")
        validate_fields(self)
