"""The run metrics of docs/problem.md §5: what a run is measured by, and when it is unsafe.

This module only measures; the cost and the safety geometry it measures with live in
:mod:`trajtrack.problem`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import numpy as np

from .dynamics import step, to_error, wrap
from .problem import in_collision, outside_workspace, segment_clearance, stage_cost
from .records import Record
from .scenario import Scenario


@dataclass(frozen=True)
class Tracking(Record):
    """Tracking sums over a run: ``error_trans`` Σ‖p − r‖ (m), ``error_rot`` Σ|wrap(θ − α)| (rad)."""

    error_trans: float
    error_rot: float


@dataclass(frozen=True)
class Official(Tracking):
    """The course's sums (the state after a step against the reference before it) and
    ``avg_iter_ms``, the mean time of controller plus one simulated step (ms)."""

    avg_iter_ms: float


@dataclass(frozen=True)
class StepTimes(Record):
    """The controller's own time a step (ms): median, 99th percentile and largest."""

    median: float
    p99: float
    max: float


@dataclass(frozen=True, kw_only=True)
class RunMetrics(Record):
    """The metrics of one run (docs/problem.md §5): the keys of metrics.json.

    ``steps`` N; ``official``/``aligned`` the tracking sums; ``cost`` the discounted J and
    ``mean_stage_cost`` the undiscounted mean stage cost; ``collisions`` and
    ``out_of_bounds`` the samples x_1..x_N in an obstacle or outside the workspace;
    ``path_collisions`` the segments p_t → p_{t+1} that meet an obstacle or leave it and
    ``min_clearance`` (m) their least clearance; ``step_time_ms``; ``build_time_s`` the
    controller's set-up and ``compile_time_s`` the part of it spent compiling C (0: its
    libraries came from the cache); ``compiled`` whether its solver is generated C; ``clipped_controls``
    and ``non_finite_controls`` the outputs clipped into U or replaced by a stop; ``solver``
    the count of each step status; ``controller_weights`` the controller's own cost weights
    (None: the scenario's); ``design`` what a controller resolved for the run (CEC's design).
    """

    controller: str = ""
    seed: int = 0
    noise: bool = True
    steps: int
    official: Official
    aligned: Tracking
    cost: float
    mean_stage_cost: float
    collisions: int
    out_of_bounds: int
    path_collisions: int
    min_clearance: float
    step_time_ms: StepTimes
    build_time_s: float = 0.0
    compile_time_s: float = 0.0
    compiled: bool = False
    clipped_controls: int = 0
    non_finite_controls: int = 0
    solver: dict[str, int] = field(default_factory=dict)
    controller_weights: dict[str, Any] | None = None
    design: dict[str, Any] | None = None

    @property
    def unsafe_steps(self) -> int:
        """:func:`unsafe_steps` of this run."""
        return unsafe_steps(self)

    @property
    def unsafe(self) -> bool:
        """:func:`is_unsafe`: whether this run is unsafe."""
        return is_unsafe(self)


def _tracking_sums(p: np.ndarray, th: np.ndarray, r: np.ndarray) -> dict[str, float]:
    return {"error_trans": float(np.sum(np.linalg.norm(p - r[:, :2], axis=1))),
            "error_rot": float(np.sum(np.abs(wrap(th - r[:, 2]))))}


def _step_times(step_time_s: np.ndarray) -> StepTimes:
    if len(step_time_s) == 0:
        return StepTimes(0.0, 0.0, 0.0)
    ms = 1e3 * np.asarray(step_time_s)
    return StepTimes(float(np.median(ms)), float(np.percentile(ms, 99)), float(np.max(ms)))


def compute_metrics(scenario: Scenario, states: np.ndarray, refs: np.ndarray, controls: np.ndarray,
                    step_time_s: np.ndarray, iter_time_s: np.ndarray, **run: Any) -> RunMetrics:
    """The metrics of a run of N steps, with the cost of the scenario's weights.

    states (N+1, 3) x_0..x_N; refs (N+1, 3) r_0..r_N; controls (N, 2) u_0..u_{N-1};
    step_time_s (N,) the controller's own time; iter_time_s (N,) controller plus one
    simulated step; ``run``: the :class:`RunMetrics` fields the run itself gives
    (controller, seed, noise, build_time_s, solver, …).
    """
    weights = scenario.weights
    n = len(controls)
    avg_iter_ms = float(1e3 * np.mean(iter_time_s)) if n else 0.0
    costs = stage_cost(to_error(states[:-1], refs[:-1]), controls, weights)
    p = states[1:, :2]
    return RunMetrics(
        steps=n,
        official=Official(**_tracking_sums(states[1:, :2], states[1:, 2], refs[:-1]), avg_iter_ms=avg_iter_ms),
        aligned=Tracking(**_tracking_sums(states[1:, :2], states[1:, 2], refs[1:])),
        cost=float(np.sum(weights.gamma ** np.arange(n) * costs)),
        mean_stage_cost=float(np.mean(costs)) if n else 0.0,
        collisions=int(np.sum(in_collision(scenario, p))),
        out_of_bounds=int(np.sum(outside_workspace(scenario, p))),
        **path_safety(scenario, states),
        step_time_ms=_step_times(step_time_s),
        **run,
    )


def path_safety(scenario: Scenario, states: np.ndarray) -> dict[str, Any]:
    """Safety along the path x_0 → x_1 → … → x_N (states (N+1, ≥ 2)), not only at samples.

    ``path_collisions``: steps t whose segment p_t → p_{t+1} meets an obstacle or leaves
    the workspace; ``min_clearance`` (m): the least clearance of any segment (its end points
    included) to an obstacle's edge or the workspace boundary, negative inside an obstacle
    or outside the workspace (inf for a run of no steps).
    """
    p = np.asarray(states, dtype=float)[:, :2]
    clear = segment_clearance(scenario, p[:-1], p[1:])
    return {"path_collisions": int(np.sum(clear < 0)),
            "min_clearance": float(np.min(clear)) if len(clear) else math.inf}


def step_risk(scenario: Scenario, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """The predicted risk of each step taken: p_t = P(x_{t+1} in an obstacle or outside the
    workspace | x_t, u_t), t = 0..N−1, for x_{t+1} = F(x_t, u_t) + w, w ~ N(0, diag σ²),
    each obstacle's and side's :meth:`~trajtrack.shapes.Shape.hit_probability` (exact for a
    disc and a side, a bound for other shapes) at the larger of σ_x, σ_y, the events taken
    as independent. Summed over a run it is the expected number of sample collisions, what
    the observed count calibrates."""
    s = max(scenario.sigma[0], scenario.sigma[1])
    mu = step(np.asarray(states)[:-1], np.asarray(controls), scenario.dt, model=scenario.model)[:, :2]
    clear = np.ones(len(mu))
    for shape in scenario.obstacles:
        clear = clear * (1 - shape.hit_probability(mu, s, scenario.robot_radius))
    for side in scenario.sides:
        clear = clear * (1 - side.hit_probability(mu, s))
    return 1 - clear


def unsafe_steps(metrics: Mapping[str, Any]) -> int:
    """Steps of a run that are unsafe: the sample x_{t+1} in an obstacle or outside the
    workspace, or the segment p_t → p_{t+1} meeting an obstacle or leaving it (a step counted
    by both is counted by each)."""
    return int(metrics["collisions"] + metrics["out_of_bounds"] + metrics["path_collisions"])


def is_unsafe(metrics: Mapping[str, Any]) -> bool:
    """The one definition of an unsafe run (docs/problem.md §5): a sample in an obstacle or
    outside the workspace, or a path segment that meets an obstacle or leaves the workspace."""
    return unsafe_steps(metrics) > 0


def unsafe_runs(runs: Iterable[Mapping[str, Any]]) -> int:
    """How many of the runs (their metrics, :class:`RunMetrics` or its dict) are unsafe (:func:`is_unsafe`)."""
    return sum(1 for m in runs if is_unsafe(m))
