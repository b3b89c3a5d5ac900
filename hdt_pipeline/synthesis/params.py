"""Parameters of ``hdt synthesize``: one frozen dataclass, validated on creation."""

from __future__ import annotations

import dataclasses

from ..errors import ParameterError
from ..params import check_choice, check_range

METHODS = ("pixel", "quilt", "hybrid")
MAX_SIZE = 16384


@dataclasses.dataclass(frozen=True)
class SynthesisParams:
    """What to synthesize and how.

    Attributes
    ----------
    width, height : int in [1, 16384], default 256
        Output tile size in texels; any value (need not be a multiple of the patch).
    method : "pixel" | "quilt" | "hybrid", default "hybrid"
    seed : int >= 0, default 0
        Seeds every random choice; the same seed gives the same source map.
    tileable : bool, default False
        Toroidal synthesis: the tile wraps around without a seam.
        Quilt and hybrid then need ``width, height >= patch + overlap``.
    patch : int in [4, 512], default 32
        Patch side (quilt, hybrid); must fit in the exemplar.
    overlap : int in [1, patch - 1], default 8
        Overlap of neighbouring patches (quilt, hybrid).
    tolerance : float in [0, 1], default 0.1
        Efros-Freeman: a patch is drawn at random among those whose overlap
        error is within ``(1 + tolerance)`` of the best.
    threshold : float in [0, 2], default 0.15
        Hybrid: overlap texels whose error (squared feature distance between the
        two patches, relative to the mean over all texels, so 2 = unrelated) is
        above it are re-synthesized pixel by pixel.
    k : int in [0, 16], default 4
        Size of the k-coherence sets (pixel, hybrid); 0 = Ashikhmin candidates only.
    levels : int in [1, 8], default 3
        Pyramid levels of the pixel method (fewer if the exemplar is too small).
    passes : int in [1, 16], default 2
        Correction passes per level (pixel) or over the marked texels (hybrid).
    radius : int in [1, 4], default 2
        Neighbourhood radius of pixel matching: (2 radius + 1)^2 texels.
    coherence : float in [0, 4], default 0.2
        Pixel: preference for coherent runs (Ashikhmin). A candidate pays this
        much for each of the texel's 8 neighbours it does not continue (whose
        source is not the candidate's exemplar neighbour), in units of the mean
        distance of two unrelated finest-level texels; 0 = plain neighbourhood
        matching. The same cost at every level weighs most at the coarse
        levels, whose box-filtered features hold the least detail to match.
    max_features : int in [1, 64], default 16
        Features beyond this many are reduced by PCA before matching.
    metric_conditions : int in [1, 100000], default 32
        Conditions (seeded random sample; all when fewer) the metrics are computed on.
    """

    width: int = 256
    height: int = 256
    method: str = "hybrid"
    seed: int = 0
    tileable: bool = False
    patch: int = 32
    overlap: int = 8
    tolerance: float = 0.1
    threshold: float = 0.15
    k: int = 4
    levels: int = 3
    passes: int = 2
    radius: int = 2
    coherence: float = 0.2
    max_features: int = 16
    metric_conditions: int = 32

    def __post_init__(self) -> None:
        check_range("width", self.width, 1, MAX_SIZE, integer=True)
        check_range("height", self.height, 1, MAX_SIZE, integer=True)
        check_choice("method", self.method, METHODS)
        check_range("seed", self.seed, 0, 2**63 - 1, integer=True)
        if not isinstance(self.tileable, bool):
            raise ParameterError("tileable", f"expected true or false, got {self.tileable!r}")
        check_range("patch", self.patch, 4, 512, integer=True)
        check_range("overlap", self.overlap, 1, self.patch - 1, integer=True)
        check_range("tolerance", self.tolerance, 0.0, 1.0)
        check_range("threshold", self.threshold, 0.0, 2.0)
        check_range("k", self.k, 0, 16, integer=True)
        check_range("levels", self.levels, 1, 8, integer=True)
        check_range("passes", self.passes, 1, 16, integer=True)
        check_range("radius", self.radius, 1, 4, integer=True)
        check_range("coherence", self.coherence, 0.0, 4.0)
        check_range("max_features", self.max_features, 1, 64, integer=True)
        check_range("metric_conditions", self.metric_conditions, 1, 100000, integer=True)
        if self.tileable and self.method != "pixel":
            need = self.patch + self.overlap
            for field in ("width", "height"):
                if getattr(self, field) < need:
                    raise ParameterError(
                        field,
                        f"a tileable {self.method} tile needs at least patch + overlap = {need} "
                        f"texels, got {getattr(self, field)}",
                    )

    @property
    def patch_based(self) -> bool:
        """True for the methods that place patches (quilt, hybrid)."""
        return self.method in ("quilt", "hybrid")
