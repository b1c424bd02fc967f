"""Stage cost and the run metrics of SPEC §3."""

from __future__ import annotations

from typing import Any

import numpy as np

from .dynamics import inside_discs, outside_box, to_error, wrap
from .scenario import Scenario, Weights


def heading_cost(theta_err: np.ndarray, form: str, cos=np.cos) -> np.ndarray:
    """h(θ̃): 1 − cos θ̃ ("1-cos") or (1 − cos θ̃)² ("(1-cos)^2"); ``cos`` may be a symbolic
    one (e.g. casadi.cos) to build the same cost in a solver."""
    h = 1.0 - cos(theta_err)
    return h * h if form == "(1-cos)^2" else h


def stage_cost(e: np.ndarray, u: np.ndarray, weights: Weights) -> np.ndarray:
    """p̃ᵀQp̃ + q·h(θ̃) + uᵀRu for error states e (..., 3) and controls u (..., 2) -> (...)."""
    e = np.asarray(e, dtype=float)
    u = np.asarray(u, dtype=float)
    Q, R = weights.Q, weights.R
    return (Q[0] * e[..., 0] ** 2 + Q[1] * e[..., 1] ** 2
            + weights.q * heading_cost(e[..., 2], weights.heading_cost)
            + R[0] * u[..., 0] ** 2 + R[1] * u[..., 1] ** 2)


def obstacle_arrays(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Obstacle centres (n, 2) and radii (n,) in m."""
    centers = np.array([o.center for o in scenario.obstacles], dtype=float).reshape(-1, 2)
    radii = np.array([o.radius for o in scenario.obstacles], dtype=float)
    return centers, radii


def _tracking_sums(p: np.ndarray, th: np.ndarray, r: np.ndarray) -> dict[str, float]:
    return {"error_trans": float(np.sum(np.linalg.norm(p - r[:, :2], axis=1))),
            "error_rot": float(np.sum(np.abs(wrap(th - r[:, 2]))))}


def compute_metrics(scenario: Scenario, states: np.ndarray, refs: np.ndarray, controls: np.ndarray,
                    step_time_s: np.ndarray, iter_time_s: np.ndarray,
                    weights: Weights | None = None) -> dict[str, Any]:
    """Metrics of a run of N steps.

    states (N+1, 3) x_0..x_N; refs (N+1, 3) r_0..r_N; controls (N, 2) u_0..u_{N-1};
    step_time_s (N,) the controller's own time; iter_time_s (N,) controller plus one
    simulated step. ``weights`` default to the scenario's (the reported cost).
    """
    weights = weights or scenario.weights
    n = len(controls)
    official = _tracking_sums(states[1:, :2], states[1:, 2], refs[:-1])
    official["avg_iter_ms"] = float(1e3 * np.mean(iter_time_s)) if n else 0.0
    aligned = _tracking_sums(states[1:, :2], states[1:, 2], refs[1:])
    costs = stage_cost(to_error(states[:-1], refs[:-1]), controls, weights)
    centers, radii = obstacle_arrays(scenario)
    p = states[1:, :2]
    ms = 1e3 * np.asarray(step_time_s)
    return {
        "steps": n,
        "official": official,
        "aligned": aligned,
        "cost": float(np.sum(weights.gamma ** np.arange(n) * costs)),
        "mean_stage_cost": float(np.mean(costs)) if n else 0.0,
        "collisions": int(np.sum(inside_discs(p, centers, radii))),
        "out_of_bounds": int(np.sum(outside_box(p, scenario.workspace))),
        "step_time_ms": {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)),
                         "max": float(np.max(ms))} if n else {"median": 0.0, "p99": 0.0, "max": 0.0},
    }
