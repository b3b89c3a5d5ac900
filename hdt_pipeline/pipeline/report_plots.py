"""The report's figures (matplotlib, PNG bytes): what a run's tables say better as a picture.

- :func:`stage_times`: each stage's seconds, split into its own timed steps
  where its summary has them (``seconds`` / ``timings`` dicts); a cached
  stage shows its time in the run that made it (:func:`stage_seconds`);
- :func:`synthesis_metrics`: the quality metrics of every synthesis of the
  run, one group of bars per synthesis (labelled with its method);
- :func:`kept_error`: the analysis's reconstruction error against the kept
  count per analysed material (labelled with its method): for each k, the
  error score of the first condition the ranking drops when k are kept;
- :func:`time_against_kept`: the paper's Fig. 7, the seconds of the feature
  step synthesis matches on against the kept count (measured by
  :func:`hdt_pipeline.analysis.kept_timing.time_against_kept`), with the
  analysis stage's own point at its kept count.

Each returns None when the run has nothing to draw.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

#: figure size (inches) and resolution of every plot
SIZE, DPI = (6.4, 3.4), 100


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def _figure():
    """A figure on its own Agg canvas and its one axes (no pyplot: no global figure
    manager, nothing to close)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=SIZE)
    FigureCanvasAgg(fig)
    return fig, fig.subplots()


def _steps(summary: dict) -> dict[str, float]:
    for key in ("seconds", "timings"):
        steps = summary.get(key)
        if isinstance(steps, dict):
            return {
                k: float(v)
                for k, v in steps.items()
                if isinstance(v, int | float) and k not in ("total", "seconds_total")
            }
    return {}


def stage_seconds(stage: dict) -> float:
    """A stage's seconds for the time plot: this run's, or for a cached stage the run's that
    made it (``seconds_when_ran``, else the sum of its timed steps)."""
    if stage.get("status") != "cached":
        return float(stage["seconds"])
    made = stage.get("seconds_when_ran")
    return float(made) if made is not None else sum(_steps(stage.get("summary", {})).values())


def stage_times(run: dict) -> bytes | None:
    """Horizontal bars: each stage's seconds, its timed steps stacked inside the bar."""
    stages = run.get("stages", {})
    if not stages:
        return None
    fig, ax = _figure()
    names = list(stages)
    totals = [stage_seconds(stages[key]) for key in names]
    # a step's name goes inside its segment when it fits: about 100 characters of the
    # 7 pt labels span the axis, which spans the longest stage
    per_char = max(totals, default=0.0) / 100
    cached = False
    for y, (key, total) in enumerate(zip(names, totals, strict=True)):
        steps = _steps(stages[key].get("summary", {}))
        cached = cached or stages[key].get("status") == "cached"
        left = 0.0
        for j, (step, s) in enumerate(steps.items()):
            if s <= 0 or left + s > total * 1.001:
                continue
            ax.barh(y, s, left=left, color=f"C{j % 10}", edgecolor="white")
            if s > (len(step) + 1) * per_char:
                ax.text(left + s / 2, y, step, ha="center", va="center", fontsize=7)
            left += s
        ax.barh(y, total - left, left=left, color="#bbbbbb", edgecolor="white")
        ax.text(total, y, f" {total:.1f} s", va="center", fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("seconds (grey: not split into steps)")
    ax.set_title("time per stage" + (" (cached stages: when they ran)" if cached else ""))
    return _png(fig)


def synthesis_metrics(run: dict) -> bytes | None:
    """Grouped bars: the metrics of each synthesis stage, labelled ``stage (method)``."""
    found = {
        f"{key} ({st['summary'].get('method', '?')})": st["summary"]["metrics"]
        for key, st in run.get("stages", {}).items()
        if isinstance(st.get("summary", {}).get("metrics"), dict)
    }
    if not found:
        return None
    names = sorted({m for v in found.values() for m, x in v.items() if isinstance(x, float)})
    fig, ax = _figure()
    width = 0.8 / len(found)
    x = np.arange(len(names))
    positive = True
    for i, (label, metrics) in enumerate(found.items()):
        values = [metrics.get(m, np.nan) for m in names]
        bars = ax.bar(x + i * width, values, width, label=label)
        ax.bar_label(bars, [f"{v:.3g}" for v in values], fontsize=7)
        positive = positive and all(v > 0 for v in values if np.isfinite(v))
    if positive:  # the metrics span decades: each bar readable
        ax.set_yscale("log")
    ax.set_xticks(x + 0.4 - width / 2, names, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("value" + (" (log)" if positive else ""))
    ax.set_title(
        "synthesis metrics per synthesis (lower is better, but coherence_variance_kept)",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    return _png(fig)


def kept_error(stores: dict[str, Path]) -> bytes | None:
    """Lines: error against kept count for each store's analysis (``label -> store path``)."""
    from ..store import groups, has_group, read_group

    fig, ax = _figure()
    drawn = False
    for label, path in stores.items():
        if not has_group(path, groups.ANALYSIS):
            continue
        arrays, attrs = read_group(path, groups.ANALYSIS, only=("ranking", "drop_error", "error"))
        order = arrays["ranking"]
        score = arrays.get("drop_error", arrays["error"])
        curve = score[order]
        k = np.arange(curve.size)
        finite = np.isfinite(curve)
        ax.plot(k[finite], curve[finite], label=f"{label} ({attrs.get('method')})")
        ax.axvline(attrs.get("keep", 0), color="grey", lw=0.8, ls=":")
        drawn = True
    if not drawn:
        return None
    ax.set_yscale("log")
    ax.set_xlabel("conditions kept (dotted: the run's kept count)")
    unit = attrs.get("error_unit", "")
    ax.set_title(f"reconstruction error against kept count\n({unit})", fontsize=9)
    ax.set_ylabel("error of the next dropped")
    ax.legend(fontsize=8)
    return _png(fig)


def time_against_kept(
    timing: dict, label: str, stage_seconds: float | None, source: str = "measured for this report"
) -> bytes | None:
    """Seconds against kept conditions (log-log), the paper's Fig. 7.

    Parameters
    ----------
    timing : :func:`hdt_pipeline.analysis.kept_timing.time_against_kept`'s result
    label : the material and method, for the title
    stage_seconds : the analysis stage's own ``seconds.features`` at its kept
        count (None: not known); drawn as its own marker, and extrapolated
        linearly in the kept count to every condition (dotted)
    source : the legend of the measured curve (when and for what it was measured)
    """
    counts, seconds = timing["counts"], timing["seconds"]
    if not counts and stage_seconds is None:
        return None
    fig, ax = _figure()
    ax.loglog(counts, seconds, "o-", label=source)
    kept, n = timing["kept"], timing["conditions"]
    if stage_seconds is not None:
        ax.loglog([kept], [stage_seconds], "*", ms=12, color="C3", label="the analysis stage")
        if n > kept:
            ax.loglog(
                [kept, n], [stage_seconds, stage_seconds * n / kept], ":", color="C3",
                label=f"extrapolated (linear) to all {n}",
            )  # fmt: skip
    from matplotlib.ticker import FuncFormatter, NullFormatter

    ticks = sorted({*counts, kept, n})
    ax.set_xticks(ticks, [str(t) for t in ticks], fontsize=8)
    ax.xaxis.set_minor_formatter(NullFormatter())
    for which in ("major", "minor"):
        getattr(ax.yaxis, f"set_{which}_formatter")(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.tick_params(axis="y", which="both", labelsize=8)
    ax.set_xlabel("kept conditions (the first of the kept set in ranking order)")
    ax.set_ylabel("seconds (wall)")
    ax.set_title(f"feature step time against kept conditions: {label}", fontsize=9)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    return _png(fig)
