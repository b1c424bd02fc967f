"""Studies: named controller variants run over the same noise seeds, and their summaries.

A :class:`Variant` is a named controller set-up (registry name and keyword options); a
:class:`Study` runs each variant of one scenario over the same seeds, in this process or
as Ray tasks. :func:`summarize` gives mean (with its 95 % bootstrap interval), std, min and
max of each summary metric and the unsafe-run rate with its exact intervals;
:func:`paired_differences` compares variants on the same seeds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from . import validation as check
from .controllers import check_name, check_options, controller_class
from .distributed import Cell, run_cells
from .errors import ConfigError
from .metrics import unsafe_runs
from .records import lookup
from .scenario import Scenario
from .simulate import SimResult
from .statistics import mean_ci, paired, rate_ci, rate_upper

# Metrics summarised per variant, by their dotted names in metrics.json (records.lookup).
SUMMARY_METRICS = (
    "official.error_trans", "official.error_rot", "official.avg_iter_ms",
    "aligned.error_trans", "aligned.error_rot", "cost", "mean_stage_cost",
    "collisions", "out_of_bounds", "path_collisions", "min_clearance", "clipped_controls",
    "non_finite_controls", "step_time_ms.median", "step_time_ms.p99", "step_time_ms.max", "build_time_s",
    "compile_time_s",
)


@dataclass(frozen=True)
class Variant:
    """A named controller set-up: registry ``controller`` name and keyword ``options``,
    checked against the controller's settings when the variant is made."""

    name: str
    controller: str
    options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check.name("variant.name", self.name)
        check_options(self.controller, self.options, f"variant {check.shown(self.name)}.controller")


def flatten(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Every metric of a run (its RunMetrics or their dict) by dotted name:
    {"official.error_trans": ..., ...}."""
    out: dict[str, Any] = {}
    for k, v in metrics.items():
        if isinstance(v, Mapping):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def summarize(results: Sequence[SimResult]) -> dict[str, Any]:
    """:func:`summarize_metrics` of the runs' metrics."""
    return summarize_metrics([r.metrics for r in results])


def summarize_metrics(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Over runs (their RunMetrics, or the dicts of metrics.json): mean with its 95 % bootstrap interval (``low``,
    ``high``: statistics.mean_ci), std, min and max of each summary metric; ``unsafe_runs``
    (metrics.is_unsafe) and ``unsafe_rate`` (estimate with its Clopper–Pearson interval and
    ``upper``, the one-sided 95 % upper bound); solver statuses summed."""
    stats: dict[str, Any] = {}
    for key in SUMMARY_METRICS:
        x = np.array([lookup(m, key) for m in runs], dtype=float)
        ci = mean_ci(x) if np.all(np.isfinite(x)) else None
        stats[key] = {"mean": float(x.mean()), "std": float(x.std()), "min": float(x.min()), "max": float(x.max()),
                      "low": ci.low if ci else float("nan"), "high": ci.high if ci else float("nan")}
    solver: dict[str, int] = {}
    for m in runs:
        for k, v in m["solver"].items():
            solver[k] = solver.get(k, 0) + v
    k, n = unsafe_runs(runs), len(runs)
    rate = {**rate_ci(k, n).to_dict(), "upper": rate_upper(k, n)}
    return {"runs": n, "unsafe_runs": k, "unsafe_rate": rate, "solver": solver, "metrics": stats}


PAIRED_METRICS = ("aligned.error_trans", "official.error_trans", "mean_stage_cost", "min_clearance")


def paired_differences(results: dict[str, Sequence[SimResult]],
                       metrics: Sequence[str] = PAIRED_METRICS) -> list[dict[str, Any]]:
    """Every pair of variants (a, b) run on the same seeds: for each metric the mean of
    a − b with its 95 % bootstrap interval and the Wilcoxon signed-rank p-value."""
    names = list(results)
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            ra, rb = results[a], results[b]
            if [r.seed for r in ra] != [r.seed for r in rb] or len(ra) < 2:
                continue
            out.append({"a": a, "b": b, **{key: paired(np.array([lookup(r.metrics, key) for r in ra]),
                                                       np.array([lookup(r.metrics, key) for r in rb])).to_dict()
                                           for key in metrics}})
    return out


def check_seeds(n: Any, field: str = "seeds", start: Any = 0) -> list[int]:
    """Seeds start..start+n−1 for an integer n in [1, MOST_RUNS] and an integer start ≥ 0
    whose last seed is at most MOST_SEED, else ConfigError naming ``field`` (or --seed-start)."""
    k = check.integer("--seed-start", start, 0, check.MOST_SEED)
    n = check.integer(field, n, 1, check.MOST_RUNS)
    if k + n - 1 > check.MOST_SEED:
        raise ConfigError("--seed-start", f"must leave room for {n:,} seeds below {check.MOST_SEED:,}, got {k:,}")
    return list(range(k, k + n))


@dataclass
class Study:
    """Variants of one scenario run over the same seeds; ``results[name]`` holds one
    SimResult per seed."""

    scenario: Scenario
    variants: list[Variant]
    seeds: list[int]
    noise: bool = True
    kind: str = "compare"
    results: dict[str, list[SimResult]] = field(default_factory=dict)

    def run(self, progress: bool = True, use_ray: bool = False) -> "Study":
        """Build each variant's controller once, then simulate it for every seed: in this
        process, or with ``use_ray`` as Ray tasks, the builds included
        (:func:`~trajtrack.distributed.run_cells`)."""
        cells = [Cell(v.name, self.scenario, controller_class(v.controller), v.options, self.seeds, self.noise)
                 for v in self.variants]
        runs = run_cells(cells, use_ray=use_ray, progress=progress)
        self.results = {v.name: r for v, r in zip(self.variants, runs)}
        return self

    def summary(self) -> dict[str, dict[str, Any]]:
        """:func:`summarize` of each variant's runs."""
        return {name: summarize(runs) for name, runs in self.results.items()}


def compare_variants(controllers: Sequence[str], options: dict[str, dict[str, Any]] | None = None) -> list[Variant]:
    """One variant per controller, named after it, with ``options[name]`` (default: none)."""
    if not controllers:
        raise ConfigError("--controllers", "name at least one controller")
    seen: set[str] = set()
    for c in controllers:
        key = check_name(c, "--controllers")       # one file spec, however its path is written
        if key in seen:
            raise ConfigError("--controllers", f"{check.shown(c)} is named twice (each controller runs once)")
        seen.add(key)
    return [Variant(c, c, dict((options or {}).get(c, {}))) for c in controllers]
