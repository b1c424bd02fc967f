"""The run metrics of docs/problem.md §5: what a run is measured by, and when it is safe.

This module only measures; the cost and the safety geometry it measures with live in
:mod:`trajtrack.problem`.
"""

from __future__ import annotations

from typing import Any, Iterable

import numpy as np

from .dynamics import to_error, wrap
from .problem import in_collision, outside_workspace, stage_cost
from .scenario import Scenario


def _tracking_sums(p: np.ndarray, th: np.ndarray, r: np.ndarray) -> dict[str, float]:
    return {"error_trans": float(np.sum(np.linalg.norm(p - r[:, :2], axis=1))),
            "error_rot": float(np.sum(np.abs(wrap(th - r[:, 2]))))}


def _step_times(step_time_s: np.ndarray) -> dict[str, float]:
    if len(step_time_s) == 0:
        return {"median": 0.0, "p99": 0.0, "max": 0.0}
    ms = 1e3 * np.asarray(step_time_s)
    return {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)), "max": float(np.max(ms))}


def compute_metrics(scenario: Scenario, states: np.ndarray, refs: np.ndarray, controls: np.ndarray,
                    step_time_s: np.ndarray, iter_time_s: np.ndarray) -> dict[str, Any]:
    """Metrics of a run of N steps, with the cost of the scenario's weights.

    states (N+1, 3) x_0..x_N; refs (N+1, 3) r_0..r_N; controls (N, 2) u_0..u_{N-1};
    step_time_s (N,) the controller's own time; iter_time_s (N,) controller plus one
    simulated step.
    """
    weights = scenario.weights
    n = len(controls)
    official = _tracking_sums(states[1:, :2], states[1:, 2], refs[:-1])
    official["avg_iter_ms"] = float(1e3 * np.mean(iter_time_s)) if n else 0.0
    aligned = _tracking_sums(states[1:, :2], states[1:, 2], refs[1:])
    costs = stage_cost(to_error(states[:-1], refs[:-1]), controls, weights)
    p = states[1:, :2]
    return {
        "steps": n,
        "official": official,
        "aligned": aligned,
        "cost": float(np.sum(weights.gamma ** np.arange(n) * costs)),
        "mean_stage_cost": float(np.mean(costs)) if n else 0.0,
        "collisions": int(np.sum(in_collision(scenario, p))),
        "out_of_bounds": int(np.sum(outside_workspace(scenario, p))),
        "step_time_ms": _step_times(step_time_s),
    }


def unsafe_steps(metrics: dict[str, Any]) -> int:
    """Steps of a run that end in a disc or outside the workspace."""
    return int(metrics["collisions"] + metrics["out_of_bounds"])


def is_safe(metrics: dict[str, Any]) -> bool:
    """A safe run: no step in a disc and none outside the workspace."""
    return unsafe_steps(metrics) == 0


def safe_runs(runs: Iterable[dict[str, Any]]) -> int:
    """How many of the runs (their metrics) are safe."""
    return sum(1 for m in runs if is_safe(m))
