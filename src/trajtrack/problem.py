"""What the problem asks (docs/problem.md §1, §3): the stage cost and the geometry of
safety (the obstacle shapes of :mod:`trajtrack.shapes`, the workspace), used alike by the controllers, the metrics, the
Gymnasium environment and the plots.

The cost functions take error states e = (p̃x, p̃y, θ̃) and controls u = (v, ω), as
NumPy arrays (..., 3) and (..., 2), or as CasADi vectors (pass ``cos=casadi.cos``) so a
solver builds exactly the same cost.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .scenario import Scenario, Weights
from .shapes import Disc, Shape, gap


def _parts(x: Any, n: int) -> tuple:
    """The n components of a NumPy array (last axis) or of a CasADi vector."""
    if isinstance(x, (np.ndarray, list, tuple, float, int)):
        x = np.asarray(x, dtype=float)
        return tuple(x[..., i] for i in range(n))
    return tuple(x[i] for i in range(n))


def heading_cost(theta_err: Any, form: str, cos=np.cos) -> Any:
    """h(θ̃): 1 − cos θ̃ ("1-cos") or (1 − cos θ̃)² ("(1-cos)^2")."""
    h = 1.0 - cos(theta_err)
    return h * h if form == "(1-cos)^2" else h


def state_cost(e: Any, weights: Weights, cos=np.cos) -> Any:
    """p̃ᵀ diag(Q) p̃ + q·h(θ̃) for error states e."""
    ex, ey, eth = _parts(e, 3)
    Q = weights.Q
    return Q[0] * ex ** 2 + Q[1] * ey ** 2 + weights.q * heading_cost(eth, weights.heading_cost, cos)


def control_cost(u: Any, weights: Weights) -> Any:
    """uᵀ diag(R) u for controls u."""
    v, om = _parts(u, 2)
    return weights.R[0] * v ** 2 + weights.R[1] * om ** 2


def stage_cost(e: Any, u: Any, weights: Weights) -> Any:
    """ℓ(e, u) = p̃ᵀQp̃ + q·h(θ̃) + uᵀRu (docs/problem.md §3) -> shape (...)."""
    return state_cost(e, weights) + control_cost(u, weights)


def motion_noise(scenario: Scenario, seed: int, steps: int) -> np.ndarray:
    """The additive motion noise w_0..w_{steps-1} ~ N(0, diag(σ²)), shape (steps, 3), drawn from ``seed``."""
    return np.random.default_rng(seed).standard_normal((steps, 3)) * np.asarray(scenario.sigma)


# ---------------------------------------------------------------- geometry
def obstacle_arrays(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The discs among the obstacles, for the robot's *centre*: their centres (n, 2) and
    radii (n,) in m, each grown by the robot's radius."""
    discs = [o for o in scenario.obstacles if isinstance(o, Disc)]
    centers = np.array([o.center for o in discs], dtype=float).reshape(-1, 2)
    radii = np.array([o.radius + scenario.robot_radius for o in discs], dtype=float)
    return centers, radii


def outside_box(p: np.ndarray, box: tuple[float, float, float, float], margin: float = 0.0) -> np.ndarray:
    """Whether positions p (..., 2) lie outside the box (x_min, x_max, y_min, y_max) shrunk by margin."""
    p = np.asarray(p, dtype=float)
    x0, x1, y0, y1 = box
    return ((p[..., 0] < x0 + margin) | (p[..., 0] > x1 - margin)
            | (p[..., 1] < y0 + margin) | (p[..., 1] > y1 - margin))


def in_collision(scenario: Scenario, p: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether robot centres p (..., 2) lie inside an obstacle of ``scenario`` grown by the
    robot's radius and by margin (docs/problem.md §3)."""
    p = np.asarray(p, dtype=float)
    hit = np.zeros(p.shape[:-1], dtype=bool)
    for shape in scenario.obstacles:
        hit |= shape.distance(p, scenario.robot_radius) < margin
    return hit


def outside_workspace(scenario: Scenario, p: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether positions p (..., 2) lie outside the workspace of ``scenario`` shrunk by margin
    (the test is on the robot's centre, not its body: the workspace bounds where the robot
    is, not a wall it may touch)."""
    return outside_box(p, scenario.workspace, margin)


def unsafe_positions(scenario: Scenario, p: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether positions p (..., 2) are unsafe: in an obstacle (grown by the robot's radius)
    or outside the workspace, each shrunk by ``margin`` (§1). A run is unsafe by
    :func:`~trajtrack.metrics.is_unsafe`, which also checks the path between samples."""
    return in_collision(scenario, p, margin) | outside_workspace(scenario, p, margin)


def workspace_clearances(px: Any, py: Any, box: tuple[float, float, float, float], margin: float = 0.0) -> list:
    """Signed distances of (px, py) to the four sides of ``box`` shrunk by margin (all ≥ 0 inside)."""
    x_lo, x_hi, y_lo, y_hi = box
    return [px - (x_lo + margin), (x_hi - margin) - px, py - (y_lo + margin), (y_hi - margin) - py]


def box_clearance(p: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    """Signed distance (m) of positions p (..., 2) to the boundary of ``box``: positive
    inside, negative outside (by the largest violated side)."""
    p = np.asarray(p, dtype=float)
    return np.minimum.reduce(workspace_clearances(p[..., 0], p[..., 1], box))


def segment_clearance(scenario: Scenario, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least clearance (m) of each segment a → b (a, b: (..., 2)) to the obstacles (grown by
    the robot's radius) and the workspace boundary; negative where the segment meets an
    obstacle or leaves the workspace (the box is convex, so a segment leaves it iff an end
    does)."""
    box = scenario.workspace
    clear = np.minimum(box_clearance(a, box), box_clearance(b, box))
    for shape in scenario.obstacles:
        clear = np.minimum(clear, shape.segment_distance(a, b, scenario.robot_radius))
    return clear


def segment_is_clear(scenario: Scenario, a: tuple[float, float], b: tuple[float, float], margin: float = 0.0) -> bool:
    """Whether one segment a → b (m) keeps ``margin`` (m) from every obstacle and from the
    workspace's sides: :func:`segment_clearance` ≥ margin for a single segment, each shape's
    :meth:`~trajtrack.shapes.Shape.segment_meets` (plain Python for a disc and a box: a
    check made every control step)."""
    x0, x1, y0, y1 = scenario.workspace
    x0, x1, y0, y1 = x0 + margin, x1 - margin, y0 + margin, y1 - margin
    if not (x0 <= a[0] <= x1 and x0 <= b[0] <= x1 and y0 <= a[1] <= y1 and y0 <= b[1] <= y1):
        return False
    grow = scenario.robot_radius + margin
    return not any(shape.segment_meets(a, b, grow) for shape in scenario.obstacles)


def segment_risk(scenario: Scenario, p: np.ndarray, q_mean: np.ndarray, sigma: float) -> np.ndarray:
    """An upper bound on the probability that the segment p → q meets an obstacle or leaves
    the workspace, q = q_mean + w, w ~ N(0, σ²I₂): p (2,) a position (m) outside every
    obstacle, q_mean (..., 2) -> (...): each side's and obstacle's bound
    (:meth:`~trajtrack.shapes.Shape.step_risk`) summed (a union bound), at most 1. ``sigma``
    ≥ each axis's σ keeps the bound where it is below ½ (docs/problem.md §4)."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q_mean, dtype=float)
    total = sum(side.step_risk(p, q, sigma) for side in scenario.sides)
    rr = scenario.robot_radius
    discs = [o for o in scenario.obstacles if isinstance(o, Disc)]
    if discs:                                             # the discs at once (the lookahead's many controls)
        total = total + np.sum(np.stack([o.step_risk(p, q, sigma, rr) for o in discs], axis=-1), axis=-1)
    for shape in scenario.obstacles:
        if not isinstance(shape, Disc):
            total = total + shape.step_risk(p, q, sigma, rr)
    return np.minimum(total, 1.0)


def hazards(scenario: Scenario) -> list[tuple[Shape, float]]:
    """Each obstacle with the robot's radius it is grown by, then each workspace side with 0
    (the centre must stay inside)."""
    return [(o, scenario.robot_radius) for o in scenario.obstacles] + [(side, 0.0) for side in scenario.sides]


def escape_direction(scenario: Scenario, p: np.ndarray) -> np.ndarray:
    """The unit vector (2,) at a position p (2,) away from the nearest of the :func:`hazards`:
    the way its distance grows."""
    p = np.asarray(p, dtype=float)
    shape, grow = min(hazards(scenario), key=lambda h: float(h[0].distance(p, h[1])))
    return -shape.nearest_direction(p, grow)


def gap_widths(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Free widths (m, negative where they overlap) between the obstacles grown by the
    robot's radius (:func:`~trajtrack.shapes.gap`): obstacle to obstacle (n, n), its
    diagonal inf; obstacle to workspace side (n, 4), the sides in
    :func:`workspace_clearances`' order (x_lo, x_hi, y_lo, y_hi)."""
    obstacles, rr = scenario.obstacles, scenario.robot_radius
    n = len(obstacles)
    to_shapes = np.array([[gap(a, b, rr) if j != i else np.inf for j, b in enumerate(obstacles)]
                          for i, a in enumerate(obstacles)]).reshape(n, n)
    to_walls = np.array([[gap(a, side, rr) for side in scenario.sides] for a in obstacles]).reshape(n, 4)
    return to_shapes, to_walls


def gaps(scenario: Scenario, wider_than: float = -1.0) -> np.ndarray:
    """Narrowest free gap (m) of each obstacle, then of each workspace side (x_lo, x_hi,
    y_lo, y_hi), to any other obstacle or side it faces, among the gaps wider than ``wider_than`` m
    (inf where there is none, as for a side no disc faces); an overlap is a gap of 0."""
    def passable(widths: np.ndarray) -> np.ndarray:
        widths = np.maximum(widths, 0.0)
        return np.where(widths > wider_than, widths, np.inf)

    to_shapes, to_walls = map(passable, gap_widths(scenario))
    return np.concatenate([np.minimum(to_shapes.min(axis=1, initial=np.inf), to_walls.min(axis=1, initial=np.inf)),
                           to_walls.min(axis=0, initial=np.inf)])


def start_margin(shape: Shape, pose: Any, grow: float, margin: float, dt: float, v_min: float = Scenario.v_min,
                 omega: tuple[float, float] = (Scenario.omega_min, Scenario.omega_max)) -> float:
    """m: the clearance that the start ``pose`` (x, y, θ) keeps from ``shape`` (grown by ``grow``):
    ``margin``·√(k + 1), k the steps of Δ = ``dt`` s at the turn rates ``omega`` (rad/s) the robot
    turns in place, while the noise moves it, until its heading is a right angle or more from
    the direction of the shape's nearest point; k = 0 where it faces away or can reverse
    (``v_min`` < 0)."""
    if v_min < 0 or margin == 0:
        return margin
    u = shape.nearest_direction(np.asarray(pose[:2], dtype=float), grow)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    alpha = math.atan2(abs(c * u[1] - s * u[0]), c * u[0] + s * u[1])   # angle from the heading to u, [0, π]
    if alpha >= math.pi / 2:
        return margin
    away, back = (omega[1], -omega[0]) if c * u[1] - s * u[0] < 0 else (-omega[0], omega[1])  # u right: turn left
    steps = min(math.ceil(turn / (rate * dt) - 1e-9) if rate > 0 else math.inf
                for turn, rate in ((math.pi / 2 - alpha, away), (math.pi / 2 + alpha, back)))
    return margin * math.sqrt(steps + 1)


def start_is_clear(scenario: Scenario, margin: float) -> bool:
    """Whether the start keeps :func:`start_margin` (``margin`` a step) from each of the
    :func:`hazards`."""
    p, turn = np.asarray(scenario.x0[:2], dtype=float), (scenario.omega_min, scenario.omega_max)
    return all(float(shape.distance(p, grow)) >= start_margin(shape, scenario.x0, grow, margin, scenario.dt,
                                                              scenario.v_min, turn)
               for shape, grow in hazards(scenario))
