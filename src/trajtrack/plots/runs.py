"""Figures of runs: trajectories on the map (one axes, or one panel per controller when
more than two are compared), tracking errors against time, step times."""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from ..dynamics import wrap
from ..scenario import Scenario
from ..simulate import SimResult
from .scene import draw_path, draw_scene
from .style import colors, legend_handles, plt

MOST_IN_ONE = 2   # more controllers than this: one panel each


def run_title(result: SimResult, name: str | None = None) -> str:
    """``name`` (default the controller), seed, aligned error, collisions and exits of a run."""
    m = result.metrics
    return (f"{name or result.controller}, seed {result.seed}: aligned error {m.aligned.error_trans:.1f} m, "
            f"collisions {m.collisions}, out of bounds {m.out_of_bounds}")


def plot_trajectory(scenario: Scenario, results: SimResult | Sequence[SimResult], title: str | None = None,
                    ax: plt.Axes | None = None, labels: Sequence[str] | None = None) -> plt.Figure:
    """Trajectory figure on one axes: workspace, obstacles, reference, one path per result in
    its controller's colour (legend: ``labels``, default the controller names, then the
    reference and every marker drawn)."""
    results = [results] if isinstance(results, SimResult) else list(results)
    fig = ax.figure if ax is not None else plt.figure(figsize=(6.4, 6.4))
    ax = ax or fig.add_subplot()
    draw_scene(ax, scenario)
    kinds: set[str] = set()
    names = list(labels or [r.controller for r in results])
    cmap = colors(names)
    for r, label in zip(results, names):
        kinds |= draw_path(ax, scenario, r, color=cmap[label], label=label)
    lines = [line for line in ax.lines if line.get_label() in names]
    ax.legend(handles=lines + legend_handles(kinds), loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title(title or (run_title(results[0], names[0]) if len(results) == 1 else "trajectories"), fontsize=9)
    return fig


def panel_grid(n: int, width: float = 3.6, height: float = 3.8, **options) -> tuple[plt.Figure, list[plt.Axes]]:
    """A figure of ``n`` panels (2 columns for 4, else up to 3), the spare ones removed."""
    cols = 2 if n == 4 else min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False, **options)
    for ax in list(axes.flat)[n:]:
        fig.delaxes(ax)
    return fig, list(axes.flat)[:n]


def plot_trajectories(scenario: Scenario, runs: Mapping[str, SimResult], title: str = "trajectories") -> plt.Figure:
    """The runs by name on one map (at most two), else one panel per name (small multiples,
    the same view in each) with one legend of the reference and markers below."""
    if len(runs) <= MOST_IN_ONE:
        return plot_trajectory(scenario, list(runs.values()), title=title, labels=list(runs))
    fig, axes = panel_grid(len(runs), sharex=True, sharey=True)
    kinds: set[str] = set()
    cmap = colors(runs)
    for ax, (name, r) in zip(axes, runs.items()):
        draw_scene(ax, scenario)
        kinds |= draw_path(ax, scenario, r, color=cmap[name], label=name)
        ax.set_title(run_title(r, name).replace(": ", "\n", 1), fontsize=8, color=cmap[name])
        ax.label_outer()
    handles = legend_handles(kinds)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=8, frameon=False)
    return fig


def tracking_errors(scenario: Scenario, result: SimResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time (s), position error (m) and |heading error| (rad), each (N+1,), at steps 0..N."""
    e = result.states - result.refs
    return np.arange(len(e)) * scenario.dt, np.linalg.norm(e[:, :2], axis=1), np.abs(wrap(e[:, 2]))


def plot_errors(scenario: Scenario, runs: SimResult | Sequence[SimResult] | Mapping[str, Sequence[SimResult]]
                ) -> plt.Figure:
    """Position and heading error against time: one line per result, or for a mapping
    name -> runs over seeds, the median and the 10–90 % band of each, in their colours."""
    if isinstance(runs, SimResult):
        runs = [runs]
    groups = dict(runs) if isinstance(runs, Mapping) else {r.controller: [r] for r in runs}
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    seeds, cmap = max(len(g) for g in groups.values()), colors(groups)
    for name, group in groups.items():
        errs = [tracking_errors(scenario, r) for r in group]
        t, color = errs[0][0], cmap[name]
        for ax, k in ((a1, 1), (a2, 2)):
            e = np.array([x[k] for x in errs])
            ax.plot(t, np.median(e, axis=0), lw=1.2, color=color, label=name)
            if len(group) > 1:
                ax.fill_between(t, np.percentile(e, 10, axis=0), np.percentile(e, 90, axis=0),
                                color=color, alpha=0.2, lw=0)
    a1.set_ylabel("‖p − r‖ [m]")
    a2.set_ylabel("|θ − α| [rad]")
    a2.set_xlabel("time [s]")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    a1.legend(fontsize=8)
    fig.suptitle("tracking errors" + (f": median and 10–90 % over {seeds} seeds" if seeds > 1 else ""), fontsize=10)
    fig.tight_layout()
    return fig


def plot_timing(runs: Mapping[str, Sequence[SimResult]]) -> plt.Figure:
    """Distribution of the controller's own step time per name, log scale, in their colours."""
    fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(runs) + 2), 4))
    data = [np.concatenate([1e3 * r.step_time_s for r in group]) for group in runs.values()]
    boxes = ax.boxplot([np.maximum(d, 1e-4) for d in data], whis=(1, 99), showfliers=True, patch_artist=True,
                       flierprops={"markersize": 2, "alpha": 0.4}, medianprops={"color": "k"})
    cmap = colors(runs)
    for box, name in zip(boxes["boxes"], runs):
        box.set(facecolor=cmap[name], alpha=0.6)
    ax.set_xticks(range(1, len(data) + 1), list(runs), rotation=15, fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("controller time per step [ms]")
    ax.set_title("step time (box: quartiles, whiskers: 1–99 %)", fontsize=10)
    ax.grid(alpha=0.3, axis="y", which="both")
    fig.tight_layout()
    return fig
