"""What the problem asks (docs/problem.md §1, §3): the stage cost and the geometry of
safety (obstacle discs, workspace), used alike by the controllers, the metrics, the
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


# ---------------------------------------------------------------- geometry
def obstacle_arrays(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The discs the robot's *centre* must keep out of: obstacle centres (n, 2) and radii
    (n,) in m, each radius grown by the robot's radius (docs/problem.md §3: a collision is a
    centre closer than disc radius + robot radius). Every safety test and constraint on
    discs (metrics, CEC, GPI, the environment) takes its radii from here."""
    centers = np.array([o.center for o in scenario.obstacles], dtype=float).reshape(-1, 2)
    radii = np.array([o.radius + scenario.robot_radius for o in scenario.obstacles], dtype=float)
    return centers, radii


def inside_discs(p: np.ndarray, centers: np.ndarray, radii: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether positions p (..., 2) lie strictly inside any disc (centres (n, 2), radii (n,))
    grown by ``margin`` m. Returns a bool array of shape (...)."""
    p = np.asarray(p, dtype=float)
    if len(radii) == 0:
        return np.zeros(p.shape[:-1], dtype=bool)
    d = np.linalg.norm(p[..., None, :] - np.asarray(centers, dtype=float), axis=-1)
    return np.any(d < np.asarray(radii) + margin, axis=-1)


def outside_box(p: np.ndarray, box: tuple[float, float, float, float], margin: float = 0.0) -> np.ndarray:
    """Whether positions p (..., 2) lie outside the box (x_min, x_max, y_min, y_max) shrunk by margin."""
    p = np.asarray(p, dtype=float)
    x0, x1, y0, y1 = box
    return ((p[..., 0] < x0 + margin) | (p[..., 0] > x1 - margin)
            | (p[..., 1] < y0 + margin) | (p[..., 1] > y1 - margin))


def in_collision(scenario: Scenario, p: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether robot centres p (..., 2) lie inside an obstacle disc of ``scenario`` grown by
    the robot's radius and by margin."""
    return inside_discs(p, *obstacle_arrays(scenario), margin)


def outside_workspace(scenario: Scenario, p: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether positions p (..., 2) lie outside the workspace of ``scenario`` shrunk by margin
    (the test is on the robot's centre, not its body: the workspace bounds where the robot
    is, not a wall it may touch)."""
    return outside_box(p, scenario.workspace, margin)


def unsafe(scenario: Scenario, p: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether positions p (..., 2) are unsafe: in a disc or outside the workspace (§1)."""
    return in_collision(scenario, p, margin) | outside_workspace(scenario, p, margin)


def disc_clearance(px: Any, py: Any, center: Any, radius: float, squared: bool = False, sqrt=np.sqrt) -> Any:
    """Clearance of point (px, py) from a disc: ‖p − c‖ − radius, or ‖p − c‖² − radius²
    with ``squared``; negative inside. ``sqrt`` may be symbolic (casadi.sqrt)."""
    d2 = (px - center[0]) ** 2 + (py - center[1]) ** 2
    return d2 - radius ** 2 if squared else sqrt(d2) - radius


def workspace_clearances(px: Any, py: Any, box: tuple[float, float, float, float], margin: float = 0.0) -> list:
    """Signed distances of (px, py) to the four sides of ``box`` shrunk by margin (all ≥ 0 inside)."""
    x_lo, x_hi, y_lo, y_hi = box
    return [px - (x_lo + margin), (x_hi - margin) - px, py - (y_lo + margin), (y_hi - margin) - py]


def segment_distance(a: np.ndarray, b: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """Distance from each centre (n, 2) to each segment a–b (a, b: (..., 2)) -> (..., n).

    The closest point is a + τ(b − a) with τ the projection of c − a on b − a clipped
    to [0, 1] (τ = 0 for a zero-length segment)."""
    a = np.asarray(a, dtype=float)[..., None, :]
    d = np.asarray(b, dtype=float)[..., None, :] - a
    c = np.asarray(centers, dtype=float).reshape(-1, 2)
    dd = np.sum(d * d, axis=-1)
    tau = np.clip(np.sum((c - a) * d, axis=-1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(a + tau[..., None] * d - c, axis=-1)


def box_clearance(p: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    """Signed distance (m) of positions p (..., 2) to the boundary of ``box``: positive
    inside, negative outside (by the largest violated side)."""
    p = np.asarray(p, dtype=float)
    return np.minimum.reduce(workspace_clearances(p[..., 0], p[..., 1], box))


def segment_clearance(scenario: Scenario, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least clearance (m) of each segment a → b (a, b: (..., 2)) to the obstacle discs'
    edges and the workspace boundary; negative where the segment meets a disc or leaves
    the workspace (the box is convex, so a segment leaves it iff an end does)."""
    box = scenario.workspace
    clear = np.minimum(box_clearance(a, box), box_clearance(b, box))
    centers, radii = obstacle_arrays(scenario)
    if len(radii):
        clear = np.minimum(clear, np.min(segment_distance(a, b, centers) - radii, axis=-1))
    return clear


def segment_is_clear(scenario: Scenario, a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Whether one segment a → b (m) keeps out of every disc and inside the workspace:
    :func:`segment_clearance` ≥ 0 for a single segment, in plain Python (a few µs, for a
    check made every control step)."""
    x0, x1, y0, y1 = scenario.workspace
    if not (x0 <= a[0] <= x1 and x0 <= b[0] <= x1 and y0 <= a[1] <= y1 and y0 <= b[1] <= y1):
        return False
    dx, dy = b[0] - a[0], b[1] - a[1]
    dd = dx * dx + dy * dy
    centers, radii = obstacle_arrays(scenario)
    for (cx, cy), radius in zip(centers.tolist(), radii.tolist()):
        cx, cy = cx - a[0], cy - a[1]
        tau = min(max((cx * dx + cy * dy) / dd, 0.0), 1.0) if dd > 0 else 0.0
        if math.hypot(cx - tau * dx, cy - tau * dy) < radius:
            return False
    return True


def segment_risk(scenario: Scenario, p: np.ndarray, q_mean: np.ndarray, sigma: float) -> np.ndarray:
    """An upper bound on the probability that the segment p → q meets a disc or leaves the
    workspace, q = q_mean + w, w ~ N(0, σ²I₂): p (2,) a position (m) outside every disc,
    q_mean (..., 2) -> (...). A disc (c, R) is met iff q lies in it or in its shadow, the
    cone of its tangents from p beyond the chord of their tangent points; each of the two
    is bounded by one half-plane that holds it (exact Φ), the discs and the four walls
    summed (a union bound), at most 1. p inside a disc: 1. ``sigma`` ≥ each axis's σ keeps
    the bound where it is below ½ (docs/problem.md §4)."""
    from scipy.special import ndtr

    p = np.asarray(p, dtype=float)
    q = np.asarray(q_mean, dtype=float)
    total = sum(ndtr(-c / sigma) for c in workspace_clearances(q[..., 0], q[..., 1], scenario.workspace))
    centers, radii = obstacle_arrays(scenario)
    if len(radii):
        d = centers - p                                   # (n, 2)
        d0 = np.maximum(np.linalg.norm(d, axis=-1), 1e-12)   # p at a centre: inside, 1 below
        u = d / d0[:, None]
        m = q[..., None, :] - p                           # (..., n, 2)
        mu, mn = np.sum(m * u, axis=-1), m[..., 1] * u[:, 0] - m[..., 0] * u[:, 1]
        sin_a, cos_a = radii / d0, np.sqrt(np.maximum(d0 ** 2 - radii ** 2, 0.0)) / d0
        shadow = np.minimum.reduce([mu * sin_a - mn * cos_a, mu * sin_a + mn * cos_a, mu - d0 * cos_a ** 2])
        disc = radii - np.linalg.norm(q[..., None, :] - centers, axis=-1)
        total = total + np.sum(np.where(d0 > radii, ndtr(shadow / sigma) + ndtr(disc / sigma), 1.0), axis=-1)
    return np.minimum(total, 1.0)


def gap_widths(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Free widths (m, negative where they overlap) between the obstacle discs: disc to
    disc (n, n), its diagonal inf; disc to workspace side (n, 4), the sides in
    :func:`workspace_clearances`' order (x_lo, x_hi, y_lo, y_hi)."""
    centers, radii = obstacle_arrays(scenario)
    n = len(radii)
    to_discs = np.array([[float(np.linalg.norm(centers[i] - centers[j])) - radii[i] - radii[j] if j != i else np.inf
                          for j in range(n)] for i in range(n)]).reshape(n, n)
    to_walls = np.array([workspace_clearances(*c, scenario.workspace, r) for c, r in zip(centers, radii)],
                        dtype=float).reshape(n, 4)
    return to_discs, to_walls


def gaps(scenario: Scenario, wider_than: float = -1.0) -> np.ndarray:
    """Narrowest free gap (m) of each disc, then of each workspace side (x_lo, x_hi, y_lo,
    y_hi), to any other disc or side it faces, among the gaps wider than ``wider_than`` m
    (inf where there is none, as for a side no disc faces); an overlap is a gap of 0."""
    def passable(widths: np.ndarray) -> np.ndarray:
        widths = np.maximum(widths, 0.0)
        return np.where(widths > wider_than, widths, np.inf)

    to_discs, to_walls = map(passable, gap_widths(scenario))
    return np.concatenate([np.minimum(to_discs.min(axis=1, initial=np.inf), to_walls.min(axis=1, initial=np.inf)),
                           to_walls.min(axis=0, initial=np.inf)])
