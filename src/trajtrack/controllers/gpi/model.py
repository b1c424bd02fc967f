"""The discretised stochastic model: separable transition tables and stage costs.

Error-state motion (docs/problem.md §2) from grid node (t, θ̃_a, p̃x_i, p̃y_j) under control
(v_k, ω_l): the mean is x' = p̃x_i + sx(t, a, c), y' = p̃y_j + sy(t, a, c),
θ' = wrap(θ̃_a + Δω_l + α_t − α_{t+1}); the shifts do not depend on p̃, and the noise is
diagonal, so the successor distribution factors per axis:

    P(i', j', a' | t, a, i, j, k, l) = X[t, a, c, i](i') · Y[t, a, c, j](j') · Θ[t, a, l](a')

with c = pos[k, l] the control's *position factor*: under the Euler model the position
shift depends on v only (c = k, nv factors); under the exact model it depends on (v, ω),
the chord turning by ωΔ/2 (c = k·nω + l, nv·nω factors: an improvement contracts nv·nω
position sums per (t, a) instead of nv × the θ̃ nodes that all ω reach).

Each factor is stored as windows of consecutive nodes under a scheme ("gaussian" or
"interp", :mod:`~trajtrack.controllers.gpi.windows`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ... import validation as check
from ...dynamics import MODELS, error_step
from ...problem import control_cost, state_cost, unsafe_positions
from ...scenario import Scenario, Weights
from .grid import Grid
from .windows import SCHEMES, Factor, axis_weights, position_weights


def off_grid_weight(weights: Weights) -> float:
    """κ = max(Q)/(1 − γ): V is extended off the grid by κ‖p̃ − clip(p̃)‖², the state
    cost of that excess (at the larger position weight) held forever; a way back."""
    return max(weights.Q) / (1.0 - weights.gamma)


def off_grid_cost(p: np.ndarray, x_nodes: np.ndarray, y_nodes: np.ndarray, kappa: float) -> np.ndarray:
    """κ‖p̃ − clip(p̃)‖² at position errors p (..., 2) in m, clipped to the nodes' range; 0 on the grid."""
    edge = np.stack([np.clip(p[..., 0], x_nodes[0], x_nodes[-1]), np.clip(p[..., 1], y_nodes[0], y_nodes[-1])], -1)
    return kappa * np.sum((p - edge) ** 2, axis=-1)


def position_factors(nv: int, nomega: int, model: str) -> np.ndarray:
    """pos (nv, nω) int32: the position factor of control (v_k, ω_l), k under "euler",
    k·nω + l under "exact" (see the module's docstring)."""
    check.one_of("model", model, tuple(MODELS))
    if model == "euler":
        return np.repeat(np.arange(nv, dtype=np.int32)[:, None], nomega, axis=1)
    return np.arange(nv * nomega, dtype=np.int32).reshape(nv, nomega)


def separable_means(e: np.ndarray, v: np.ndarray, omega: np.ndarray, r: np.ndarray, r_next: np.ndarray,
                    dt: float, model: str = "euler") -> tuple[np.ndarray, np.ndarray]:
    """Mean successors of error states e (..., 3) from reference state r to r_next under
    ``model``, split as the factors are: positions (..., P, 2), one per position factor
    (Euler: under (v_k, 0), P = nv; exact: under (v_k, ω_l) in k·nω + l order, P = nv·nω),
    and headings (..., nω) under (0, ω_l), which depend on ω only (:func:`error_step`)."""
    e = np.asarray(e, dtype=float)[..., None, :]
    if model == "euler":
        up = np.stack([v, np.zeros_like(v)], axis=-1)
    else:
        up = np.stack([np.repeat(v, len(omega)), np.tile(omega, len(v))], axis=-1)
    uw = np.stack([np.zeros_like(omega), omega], axis=-1)
    return error_step(e, up, r, r_next, dt, model=model)[..., :2], error_step(e, uw, r, r_next, dt, model=model)[..., 2]


@dataclass(frozen=True)
class Model:
    """Transition factors and stage costs on a grid. nt time nodes, na = ntheta, etc.

    x: Factor over (nt, na, P, nx); y: Factor over (nt, na, P, ny), P position factors;
    th: Factor over (nt, na, nomega); pos (nv, nomega) the position factor of each control. Costs: ``state_cost`` (na, nx, ny) = p̃ᵀQp̃ + q·h(θ̃);
    ``penalty`` (nt, nx, ny) = collision_penalty where p̃ + r_t lies in an obstacle grown by
    the margin or outside the workspace shrunk by it; ``control_cost`` (nv, nomega) = uᵀRu.
    The stage cost of (t, a, i, j, k, l) is state_cost[a, i, j] + penalty[t, i, j]
    + control_cost[k, l].
    """

    grid: Grid
    scheme: str
    gamma: float
    x: Factor
    y: Factor
    th: Factor
    state_cost: np.ndarray
    penalty: np.ndarray
    control_cost: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    pos: np.ndarray

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """Value-table shape (nt, ntheta, nx, ny)."""
        return (self.penalty.shape[0], self.grid.ntheta, self.grid.nx, self.grid.ny)

    @property
    def n_controls(self) -> int:
        return len(self.v) * len(self.omega)

    @property
    def nbytes(self) -> int:
        """Bytes held by the tables."""
        return (self.x.nbytes + self.y.nbytes + self.th.nbytes + self.state_cost.nbytes
                + self.penalty.nbytes + self.control_cost.nbytes)

    @property
    def explicit_entries(self) -> int:
        """Entries of the explicit (nt, nx, ny, nθ, nv, nω, K) tensor, K = Kx·Ky·Kθ."""
        K = self.x.w.shape[-1] * self.y.w.shape[-1] * self.th.w.shape[-1]
        return int(np.prod(self.shape)) * self.n_controls * K

    @property
    def explicit_bytes(self) -> int:
        """Bytes of the explicit tensor with a float64 probability and an int32 index per entry."""
        return 12 * self.explicit_entries


def auto_penalty(state_cost: np.ndarray, control_cost: np.ndarray, gamma: float) -> float:
    """The ``collision_penalty="auto"`` value: the largest discounted cost any policy can incur
    on the grid, (max state cost + max control cost) / (1 − γ), i.e. staying at the worst
    tracking error of the grid forever. One unsafe step then costs more than any tracking
    error it could avoid, so the solved policy never trades a collision for tracking."""
    return float((np.max(state_cost) + np.max(control_cost)) / (1.0 - gamma))


def auto_margin(scenario: Scenario) -> float:
    """The ``margin="auto"`` value (m): the most any obstacle's :meth:`~trajtrack.shapes.Shape.step_dip`
    for a full step v_max·Δ past it grown by the robot's radius (√(R² + (v_max·Δ)²/4) − R
    past a disc of inflated radius R; less past a box's right-angled corners), plus 1.5·σ_pos,
    σ_pos the larger position noise σ. The first term keeps a full step whose two ends lie
    outside the margin clear of the obstacle; the second is 1.5 σ of one-step noise, what a
    one-step lookahead controller must absorb. No obstacles: the noise term only."""
    step = scenario.v_max * scenario.dt
    noise = 1.5 * float(max(scenario.sigma[0], scenario.sigma[1]))
    if not scenario.obstacles:
        return noise
    return max(o.step_dip(step, scenario.robot_radius) for o in scenario.obstacles) + noise


def build_model(scenario: Scenario, grid: Grid, scheme: str = "interp", weights: Weights | None = None,
                collision_penalty: float | str = "auto", margin: float | str = "auto") -> Model:
    """Precompute the transition factors and stage costs of ``scenario`` on ``grid``, under
    the scenario's kinematic model; penalties where the robot's centre is unsafe
    (``collision_penalty`` a number, or "auto": :func:`auto_penalty`; ``margin`` in m, or
    "auto": :func:`auto_margin`)."""
    if margin == "auto":
        margin = auto_margin(scenario)
    check.one_of("transitions", scheme, SCHEMES)
    weights = weights or scenario.weights
    ref = scenario.reference_table
    r_next = np.roll(ref, -1, axis=0)
    th_nodes, xn, yn = grid.theta_nodes, grid.x_nodes, grid.y_nodes
    v, om = grid.controls(scenario)
    sx, sy, st = scenario.sigma
    e0 = np.zeros((grid.ntheta, 3))
    e0[:, 2] = th_nodes

    # from p̃ = 0 (the shifts do not depend on p̃), every t at once: (nt, na, P, 2), (nt, na, nω)
    shift, heading = separable_means(e0, v, om, ref[:, None, None], r_next[:, None, None], scenario.dt, scenario.model)
    x = position_weights(shift[..., 0], xn, sx, scheme)
    y = position_weights(shift[..., 1], yn, sy, scheme)
    th = axis_weights(heading, th_nodes, st, scheme, period=2 * np.pi)
    E = np.stack(np.broadcast_arrays(xn[None, :, None], yn[None, None, :], th_nodes[:, None, None]), axis=-1)
    U = np.stack(np.meshgrid(v, om, indexing="ij"), axis=-1)
    P = np.stack(np.broadcast_arrays(xn[None, :, None], yn[None, None, :]), axis=-1) + ref[:, None, None, :2]
    hit = unsafe_positions(scenario, P, margin)
    sc_cost, u_cost = state_cost(E, weights), control_cost(U, weights)
    if collision_penalty == "auto":
        collision_penalty = auto_penalty(sc_cost, u_cost, weights.gamma)
    return Model(grid, scheme, weights.gamma, x, y, th, sc_cost,
                 collision_penalty * hit.astype(float), u_cost, v, om,
                 position_factors(len(v), len(om), scenario.model))
