"""Parameters of ``hdt synthesize``: one frozen dataclass, validated on creation."""

from __future__ import annotations

from ..errors import ParameterError
from ..params import MAX_SEED, MAX_SIZE, param, parameters, validate_fields
from .registry import PATCHES, SYNTHESIS_METHODS


@parameters
class SynthesisParams:
    """What to synthesize and how."""

    width: int = param(
        256,
        "tile width in texels; any value (need not be a multiple of the patch)",
        lo=1,
        hi=MAX_SIZE,
        integer=True,
        flag="--size",
        cli=False,
    )
    height: int = param(
        256, "tile height in texels", lo=1, hi=MAX_SIZE, integer=True, flag="--size", cli=False
    )
    method: str = param("hybrid", "synthesis method", choices=SYNTHESIS_METHODS)
    seed: int = param(
        0,
        "random seed: the same seed gives the same source map",
        lo=0,
        hi=MAX_SEED,
        integer=True,
    )
    tileable: bool = param(
        False,
        "the tile wraps around seamlessly",
        notes="Toroidal synthesis. The methods that place patches (quilt, hybrid) then\n"
        "need ``width, height >= patch + overlap``.",
    )
    patch: int = param(
        32, "patch side (quilt, hybrid); must fit in the exemplar", lo=4, hi=512, integer=True
    )
    overlap: int = param(
        8,
        "overlap of neighbouring patches (quilt, hybrid); below the patch",
        lo=1,
        hi=511,
        integer=True,
    )
    tolerance: float = param(
        0.1,
        "quilt: candidates within (1 + tolerance) of the best overlap error",
        lo=0.0,
        hi=1.0,
        notes="Efros-Freeman: a patch is drawn at random among those whose overlap\n"
        "error is within ``(1 + tolerance)`` of the best.",
    )
    reuse: float | None = param(
        None,
        "quilt, hybrid: cost of taking again an exemplar region a nearby patch took "
        "(unset: chosen per exemplar)",
        lo=0.0,
        hi=4.0,
        notes="A candidate patch pays this much (times the overlap error of an unrelated\n"
        "patch) for each patch area its exemplar window shares with the windows of\n"
        "the patches already placed within an exemplar side of it; 0 = plain\n"
        "Efros-Freeman quilting. None (the default) lets\n"
        ":func:`~hdt_pipeline.synthesis.remedy.remedied` choose: plain on an exemplar\n"
        "that is a 2D lattice or when the plain map is not visibly repetitive, else\n"
        "the lightest of 0.1, 0.2, 0.3 (with ``jitter``) whose map is not.",
    )
    jitter: bool = param(
        False,
        "quilt, hybrid: shift each row of patches by a random part of the step",
        notes="Staggers the patch grid: the rows after the first start a random\n"
        "fraction of the patch step along, so that patch corners and the seams between\n"
        "them do not line up into a lattice.",
    )
    threshold: float = param(
        0.05,
        "hybrid: overlap error above which texels are re-synthesized",
        lo=0.0,
        hi=2.0,
        notes="Overlap texels whose error (squared feature distance between the two\n"
        "patches, relative to the mean over all texels, so 2 = unrelated) is above\n"
        "it are re-synthesized pixel by pixel. 0.05 since the graph-cut seams (0.15\n"
        "before): their seams agree better, and re-synthesizing more of them lowered\n"
        "coherence and seam error on all nine real photographs (3 seeds).",
    )
    k: int = param(
        4,
        "k-coherence set size (pixel, hybrid); 0: Ashikhmin candidates only",
        lo=0,
        hi=16,
        integer=True,
    )
    levels: int = param(
        3,
        "pixel, optimize: pyramid levels (fewer if the exemplar is too small)",
        lo=1,
        hi=8,
        integer=True,
    )
    passes: int = param(
        2,
        "correction passes per level (pixel) or over the marked texels (hybrid)",
        lo=1,
        hi=16,
        integer=True,
    )
    polish: int = param(
        1,
        "hybrid: iterations of the patch-coherence polish after the re-synthesis (0: none)",
        lo=0,
        hi=16,
        integer=True,
        notes="Discrete texture optimization on the windows across the seams\n"
        "(:mod:`hdt_pipeline.synthesis.polish`): each texel near a seam takes, of the\n"
        "exemplar texels its windows' nearest exemplar windows propose, the one\n"
        "nearest their mean; then one sweep gives each texel at a seam a neighbour's\n"
        "continuation wherever that lowers its seam cost (held near the steps' choice).\n"
        "One step: a second lowered patch coherence by 1-3 % on the real photographs\n"
        "and cost about 0.2 s of a 512 x 512 tile's 2 s.",
    )
    seams: str = param(
        "graphcut",
        "hybrid: where the placed patches' seams run",
        choices=("graphcut", "strips"),
        notes="``graphcut`` moves every seam of the placed map at once by minimum cuts\n"
        "(Kwatra et al. 2003; :mod:`hdt_pipeline.synthesis.graphcut`), so that seams\n"
        "run round the exemplar's objects; ``strips`` keeps quilting's cut through\n"
        "each overlap strip alone.",
    )
    seam_repetition: float = param(
        0.3,
        "hybrid, graph-cut seams: cost of a texel showing again what a copy near it shows",
        lo=0.0,
        hi=4.0,
        notes="Per texel, in units of the features (a seam between unrelated texels\n"
        "costs about 2.8): moved seams merge copies, and two large copies of one\n"
        "exemplar region close together are the repetition an eye sees first. 0 = the\n"
        "seams go wherever the copies agree best.",
    )
    iterations: int = param(
        3,
        "optimize: search and vote iterations at each pyramid level",
        lo=1,
        hi=64,
        integer=True,
    )
    uniformity: float = param(
        0.002,
        "optimize: weight of the spatial uniformity term",
        lo=0.0,
        hi=4.0,
        notes="Kaspar et al.'s spatial uniformity: a candidate patch pays this much\n"
        "(times the distance of two unrelated patches) for each unit by which its\n"
        "exemplar texels are used more often than a uniform use would give; 0 =\n"
        "plain texture optimization.",
    )
    spread: float = param(
        0.02,
        "optimize: cost of reusing an exemplar texel already used nearby",
        lo=0.0,
        hi=4.0,
        notes="Each other output texel within about an exemplar side that already uses\n"
        "a candidate's exemplar texel adds this much (times the distance of two\n"
        "unrelated patches): the same region copied twice close together is the\n"
        "repetition an eye sees first. 0 = no such term.",
    )
    patch_radius: int = param(
        3,
        "optimize: patch radius, (2 patch_radius + 1)^2 texels (smaller on tiny levels)",
        lo=1,
        hi=8,
        integer=True,
    )
    start: str = param(
        "auto",
        "optimize: starting map of the coarsest level",
        choices=("auto", "random", "quilt"),
        notes="``quilt`` keeps the cells of regular textures, ``random`` avoids the\n"
        "lattice a quilted start leaves on stochastic ones; ``auto`` picks quilt\n"
        "when the exemplar's autocorrelation has a strong peak away from lag 0.",
    )
    radius: int = param(
        2,
        "neighbourhood radius of pixel matching: (2 radius + 1)^2 texels",
        lo=1,
        hi=4,
        integer=True,
    )
    coherence: float = param(
        0.2,
        "pixel: cost of leaving a neighbour's coherent run",
        lo=0.0,
        hi=4.0,
        notes="Preference for coherent runs (Ashikhmin). A candidate pays this much for\n"
        "each of the texel's 8 neighbours it does not continue (whose source is not\n"
        "the candidate's exemplar neighbour), in units of the mean distance of two\n"
        "unrelated finest-level texels; 0 = plain neighbourhood matching. The same\n"
        "cost at every level weighs most at the coarse levels, whose box-filtered\n"
        "features hold the least detail to match.",
    )
    max_features: int = param(
        16,
        "features kept for matching (the rest reduced by PCA)",
        lo=1,
        hi=64,
        integer=True,
    )
    metric_conditions: int = param(
        32,
        "conditions the full metrics are computed on (seeded random sample; all when fewer)",
        lo=1,
        hi=100000,
        integer=True,
    )
    metrics: str = param(
        "sample",
        "quality metrics: sample (cheap estimate) or full (every texel)",
        choices=("sample", "full"),
        notes="``sample`` estimates them from a seeded sample (2 conditions, 32 patches,\n"
        "2 windows of the tile; see :mod:`hdt_pipeline.synthesis.metrics`), at a\n"
        "cost that hardly grows with the tile; ``full`` reads ``metric_conditions``\n"
        "conditions and every texel, as the benchmarks do.",
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        if self.overlap >= self.patch:
            raise ParameterError(
                "overlap",
                f"expected a value in [1, {self.patch - 1}] (below the patch), "
                f"got {self.overlap!r}",
                value=self.overlap,
            )
        if self.tileable and SYNTHESIS_METHODS[self.method].can(PATCHES):
            need = self.patch + self.overlap
            for field in ("width", "height"):
                if getattr(self, field) < need:
                    raise ParameterError(
                        field,
                        f"a tileable {self.method} tile needs at least patch + overlap = {need} "
                        f"texels, got {getattr(self, field)}",
                    )
