"""Figures of summaries: each metric per variant with its 95 % interval (a sweep, a
comparison), and the trials of a tuning search."""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.ticker import NullFormatter

from .runs import panel_grid
from .style import colors, plt

# (summary metric, axis label); "unsafe" is the unsafe-run rate with its Clopper–Pearson interval
SWEEP_METRICS = (
    ("aligned.error_trans", "aligned position error Σ‖p_t − r_t‖ [m]"),
    ("official.error_trans", "official position error Σ‖p_{t+1} − r_t‖ [m]"),
    ("aligned.error_rot", "heading error Σ|θ − α| [rad]"),
    ("mean_stage_cost", "mean stage cost"),
    ("min_clearance", "least clearance [m]"),
    ("unsafe", "unsafe runs [%]"),
)


def interval(summary: Mapping[str, Any], key: str) -> tuple[float, float, float]:
    """(estimate, low, high) of ``key`` in a :func:`~trajtrack.study.summarize` result: a
    metric's mean with its bootstrap interval, or for "unsafe" the rate in % with its exact one."""
    if key == "unsafe":
        r = summary["unsafe_rate"]
        return 100 * r["estimate"], 100 * r["low"], 100 * r["high"]
    m = summary["metrics"][key]
    return m["mean"], m["low"], m["high"]


def plot_sweep(summaries: Mapping[str, Mapping[str, Any]], metrics: Sequence[tuple[str, str]] = SWEEP_METRICS,
               seeds: int | None = None) -> plt.Figure:
    """One panel per metric: each variant's estimate (dot, in its colour) with its 95 %
    interval (bar), the variants down the side; ``summaries``: name -> summarize result."""
    names, cmap = list(summaries), colors(summaries)
    fig, axes = panel_grid(len(metrics), width=4.2, height=0.45 * len(names) + 1.6, sharey=True)
    y = np.arange(len(names))[::-1]
    for ax, (key, label) in zip(axes, metrics):
        for yi, name in zip(y, names):
            est, low, high = interval(summaries[name], key)
            err = None if not (math.isfinite(low) and math.isfinite(high)) else [[est - low], [high - est]]
            ax.errorbar([est], [yi], xerr=err, fmt="o", color=cmap[name], ms=6, capsize=3, lw=1.5)
        ax.set_xlabel(label, fontsize=8)
        ax.set_yticks(y, names, fontsize=8)
        ax.set_ylim(-0.6, len(names) - 0.4)
        ax.grid(alpha=0.3, axis="x")
        ax.tick_params(axis="x", labelsize=8)
    runs = f" over {seeds} seeds" if seeds else ""
    fig.suptitle(f"each metric per variant: mean{runs} with its 95 % interval", fontsize=10)
    fig.tight_layout()
    return fig


def plot_trials(trials: Sequence[Mapping[str, Any]], metric: str) -> plt.Figure:
    """A tuning search: one panel per sampled parameter, each trial's mean ``metric``
    against it (log scale where the samples span more than a factor of 10); rejected
    (unsafe) trials as crosses, the best safe trial as a star."""
    keys = list(trials[0]["config"]) if trials else []
    fig, axes = panel_grid(max(1, len(keys)), width=3.4, height=3.0, sharey=True)
    safe = [t for t in trials if math.isfinite(t["score"])]
    best = min(safe, key=lambda t: t["score"]) if safe else None
    for ax, key in zip(axes, keys):
        x = np.array([float(t["config"][key]) for t in trials])
        v = np.array([t["value"] for t in trials], dtype=float)
        ok = np.array([math.isfinite(t["score"]) for t in trials])
        ax.plot(x[ok], v[ok], "o", ms=5, color="#1f77b4", label="safe trial")
        ax.plot(x[~ok], v[~ok], "x", ms=6, mew=1.5, color="0.35", label="rejected (an unsafe run)")
        if best is not None:
            ax.plot([best["config"][key]], [best["value"]], "*", ms=14, color="#e7ba52", mec="k", label="best")
        if x.min() > 0 and x.max() > 10 * x.min():
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(key, fontsize=9)
        ax.grid(alpha=0.3)
        if ax.get_subplotspec().is_first_col():
            ax.set_ylabel(f"mean {metric}", fontsize=9)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.suptitle(f"tuning: {len(trials)} trials, {len(safe)} safe", fontsize=10)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    return fig
