"""A benchmark's leaderboard: per controller over every map (pooled), per map, and the
worst maps with the command that reproduces each; written as Markdown, JSON and a
self-contained report.html. The per-step error of a run is ``aligned.error_trans / steps`` (m)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .metrics import RunMetrics, unsafe_runs
from .records import Record
from .report import environment, unsafe_cell, versions
from .statistics import mean_ci, rate_ci, rate_upper

WORST = 5  # worst maps listed per controller
LOST = 2.0  # a controller is lost on a map where its per-step error is over LOST × the best controller's there


@dataclass(frozen=True)
class ControllerRow(Record):
    """One controller over every map pooled: ``runs``, ``unsafe_runs`` with ``unsafe_rate``
    (estimate, Clopper–Pearson ``low``/``high``, one-sided 95 % ``upper``); ``per_step`` (m)
    the mean per-step error with its 95 % interval; ``bound_ratio`` that mean over the mean
    of the runs' map bounds (maps without a path left out); ``mean_stage_cost``;
    ``step_median_ms`` the median of the runs' median step times, ``step_p99_ms`` the 99th
    percentile of their p99s; ``build_time_s`` the longest build; ``lost_maps`` the maps
    where its per-step error is over LOST × the best controller's (``to_best`` of
    :class:`MapRow`), ``worst_to_best`` its largest ``to_best``."""

    controller: str
    runs: int
    unsafe_runs: int
    unsafe_rate: dict[str, float]
    per_step: dict[str, float]
    bound_ratio: float
    lost_maps: int
    worst_to_best: float
    mean_stage_cost: float
    step_median_ms: float
    step_p99_ms: float
    build_time_s: float


@dataclass(frozen=True)
class MapRow(Record):
    """One controller on one map: runs, unsafe runs, mean per-step error (m), the map's
    bound (m a step; inf: no path) and their ratio, and ``to_best`` the error over the
    least of the controllers' on this map."""

    map: str
    controller: str
    runs: int
    unsafe_runs: int
    per_step: float
    bound: float
    bound_ratio: float
    to_best: float


@dataclass(frozen=True)
class WorstMap(Record):
    """A map where ``controller`` is furthest above the bound, its worst ``seed`` and the
    ``command`` that reruns that run."""

    controller: str
    map: str
    bound_ratio: float
    seed: int
    command: str


@dataclass(frozen=True)
class Leaderboard(Record):
    """A suite's results: per controller pooled, per map × controller, the worst maps, the
    noise ``seeds``, the ``command`` that made it, the ``machine`` and the ``versions`` of
    Python and the packages the runs depend on ("casadi 3.8.2, ...")."""

    controllers: tuple[ControllerRow, ...]
    maps: tuple[MapRow, ...]
    worst: tuple[WorstMap, ...]
    seeds: tuple[int, ...]
    command: str
    machine: str
    versions: str


def per_step(m: RunMetrics) -> float:
    """A run's mean per-step error: aligned.error_trans / steps (m)."""
    return m.aligned.error_trans / m.steps


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else (math.inf if a > 0 else 1.0)


def _controller_row(c: str, runs: list[RunMetrics], bounds: list[float], mine: list[MapRow]) -> ControllerRow:
    e, b = np.array([per_step(r) for r in runs]), np.array(bounds)
    finite = np.isfinite(b)
    ratio = _ratio(float(e[finite].mean()), float(b[finite].mean())) if finite.any() else math.nan
    k, n = unsafe_runs(runs), len(runs)
    return ControllerRow(
        controller=c, runs=n, unsafe_runs=k, unsafe_rate={**rate_ci(k, n).to_dict(), "upper": rate_upper(k, n)},
        per_step=mean_ci(e).to_dict(), bound_ratio=ratio, lost_maps=sum(r.to_best > LOST for r in mine),
        worst_to_best=max(r.to_best for r in mine),
        mean_stage_cost=float(np.mean([r.mean_stage_cost for r in runs])),
        step_median_ms=float(np.median([r.step_time_ms.median for r in runs])),
        step_p99_ms=float(np.percentile([r.step_time_ms.p99 for r in runs], 99)),
        build_time_s=float(max(r.build_time_s for r in runs)))


def leaderboard(runs: dict[str, dict[str, list[RunMetrics]]], bounds: dict[str, float], configs: dict[str, str],
                seeds: list[int], command: str) -> Leaderboard:
    """The leaderboard of ``runs[map][controller]`` (one RunMetrics per seed), each map's
    bound (m a step) and the config file that reproduces it."""
    controllers = list(next(iter(runs.values())))
    error = {(name, c): float(np.mean([per_step(r) for r in runs[name][c]])) for name in runs for c in controllers}
    best = {name: min(error[name, c] for c in controllers) for name in runs}
    rows, per_map, worst = [], [], []
    for c in controllers:
        mine = [MapRow(name, c, len(runs[name][c]), unsafe_runs(runs[name][c]), error[name, c], bounds[name],
                       _ratio(error[name, c], bounds[name]), _ratio(error[name, c], best[name])) for name in runs]
        pooled = [(r, bounds[name]) for name in runs for r in runs[name][c]]
        rows.append(_controller_row(c, [r for r, _ in pooled], [b for _, b in pooled], mine))
        per_map += mine
        for row in sorted(mine, key=lambda r: -r.bound_ratio)[:WORST]:
            seed = max(runs[row.map][c], key=per_step).seed
            worst.append(WorstMap(c, row.map, row.bound_ratio, seed,
                                  f"trajtrack run --controller {c} --config {configs[row.map]} --seed {seed}"))
    return Leaderboard(tuple(rows), tuple(per_map), tuple(worst), tuple(seeds), command, environment()["machine"],
                       versions())


def tables(board: Leaderboard) -> dict[str, str]:
    """The leaderboard's tables as Markdown, by caption: pooled, per map, the worst maps."""
    pooled = ["| controller | unsafe runs [95 % CI], 95 % upper | per-step error m [95 % CI] | ratio to bound "
              f"| maps > {LOST:g}× the best (worst ×) | mean stage cost | median step ms | p99 step ms | build s (max) |",
              "|" + " --- |" * 9]
    for r in board.controllers:
        p = r.per_step
        pooled.append(f"| {r.controller} | {unsafe_cell(r)} | {p['estimate']:.4f} [{p['low']:.4f}, {p['high']:.4f}] "
                      f"| {r.bound_ratio:.3f} | {r.lost_maps} ({r.worst_to_best:.2f}) | {r.mean_stage_cost:.4f} "
                      f"| {r.step_median_ms:.3f} | {r.step_p99_ms:.2f} | {r.build_time_s:.2f} |")
    per_map = ["| map | controller | unsafe runs | per-step error m | bound m | ratio | × the best |", "|" + " --- |" * 7]
    per_map += [f"| {r.map} | {r.controller} | {r.unsafe_runs}/{r.runs} | {r.per_step:.4f} | {r.bound:.4f} "
                f"| {r.bound_ratio:.3f} | {r.to_best:.2f} |" for r in board.maps]
    worst = ["| controller | map | ratio | reproduce (its worst seed) |", "|" + " --- |" * 4]
    worst += [f"| {w.controller} | {w.map} | {w.bound_ratio:.3f} | `{w.command}` |" for w in board.worst]
    return {"Pooled over the maps": "\n".join(pooled), "Per map": "\n".join(per_map),
            f"Worst maps (largest ratio to the bound, {WORST} per controller)": "\n".join(worst)}


def _header(board: Leaderboard) -> list[str]:
    return [f"command: `{board.command}`", f"machine: {board.machine}", f"versions: {board.versions}",
            f"noise seeds: {board.seeds[0]}–{board.seeds[-1]} ({len(board.seeds)}), per-step error "
            "= aligned.error_trans / steps (m)"]


def markdown(board: Leaderboard) -> str:
    """The leaderboard as Markdown: command, machine and versions, then the pooled, per-map and
    worst-map tables."""
    lines = ["# Leaderboard", "", *(f"{line}  " for line in _header(board)), ""]
    for i, (caption, table) in enumerate(tables(board).items()):
        lines += ([] if i == 0 else ["", f"## {caption}", ""]) + [table]
    return "\n".join(lines) + "\n"


def bound_figure(board: Leaderboard) -> Any:
    """Each controller's per-step error on each map (m) against the map's noise-free bound
    (log–log; a cross where one of its runs there was unsafe), with the lines 1× and 1.5×
    the bound; maps without a path are left out. One size for any number of maps."""
    from .plots import colors, plt

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    rows = [r for r in board.maps if math.isfinite(r.bound) and r.bound > 0 and math.isfinite(r.per_step)]
    for name, color in colors([r.controller for r in board.controllers]).items():
        mine = [r for r in rows if r.controller == name]
        for unsafe, marker in ((False, "o"), (True, "x")):
            some = [r for r in mine if (r.unsafe_runs > 0) == unsafe]
            ax.plot([r.bound for r in some], [r.per_step for r in some], marker, ls="none", color=color, ms=4,
                    alpha=0.8, label=name if not unsafe else None)
    if rows:
        span = np.array([min(r.bound for r in rows), max(r.bound for r in rows)])
        for k, style in ((1.0, "-"), (1.5, "--")):
            ax.plot(span, k * span, style, color="k", lw=0.8, label=f"{k:g} × the bound")
    ax.plot([], [], "x", color="0.4", label="an unsafe run on the map")
    ax.set(xscale="log", yscale="log", xlabel="noise-free bound per step (m)", ylabel="per-step error (m)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def write_report(board: Leaderboard, path: Path) -> Path:
    """``report.html``: the leaderboard's tables (sortable) and :func:`bound_figure`."""
    from .report_html import write_html

    return write_html(path, "trajtrack bench", tables(board), {"per-step error against the bound": bound_figure(board)},
                      notes=_header(board))
