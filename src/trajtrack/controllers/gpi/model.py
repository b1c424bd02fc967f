"""The discretised stochastic model: separable transition tables and stage costs.

Error-state motion (docs/problem.md §2) from grid node (t, θ̃_a, p̃x_i, p̃y_j) under control
(v_k, ω_l): the mean is x' = p̃x_i + sx(t, a, c), y' = p̃y_j + sy(t, a, c),
θ' = wrap(θ̃_a + Δω_l + α_t − α_{t+1}); the shifts do not depend on p̃, and the noise is
diagonal, so the successor distribution factors per axis:

    P(i', j', a' | t, a, i, j, k, l) = X[t, a, c, i](i') · Y[t, a, c, j](j') · Θ[t, a, l](a')

with c = pos[k, l] the control's *position factor*: under the Euler model the position
shift depends on v only (c = k, nv factors); under the exact model it depends on (v, ω),
the chord turning by ωΔ/2 (c = k·nω + l, nv·nω factors, so the position contractions of
a sweep cost nω times more).

Each factor is stored as a window of consecutive nodes: ``lo`` (first node, int32),
``cnt`` (window length, int32) and ``w`` (weights, float64, zero-padded to K). θ̃ windows
wrap modulo ntheta; position windows are clamped to the grid (mass leaving the grid lands
on its border node).

Schemes: ``gaussian``: the 3 nodes around the nearest node to the mean, weighted by the
N(mean, σ²) likelihood and normalised (beyond the border, virtual nodes one border
spacing out whose mass is put on the border node); ``interp``: the expectation, over the
noise, of the piecewise-linear (hat function) interpolation weights of the mean — the
multilinear cell weights widened by the noise — over the window of nodes that brackets
mean ± 4σ (tail mass beyond the window lands on its end nodes).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from ... import validation as check
from ...dynamics import MODELS, error_step
from ...errors import ConfigError
from ...problem import control_cost, state_cost, unsafe_positions
from ...scenario import Scenario, Weights
from .grid import Grid, nearest_index

SCHEMES = ("gaussian", "interp")
TAIL_SIGMAS = 4.0


@dataclass(frozen=True)
class Factor:
    """The transition factor of one axis (p̃x, p̃y or θ̃): windows lo, cnt (shape S, int32)
    and weights w (S + (K,), float64)."""

    lo: np.ndarray
    cnt: np.ndarray
    w: np.ndarray

    @property
    def nbytes(self) -> int:
        return self.lo.nbytes + self.cnt.nbytes + self.w.nbytes


def _ramp_mean(mu: np.ndarray, z: np.ndarray, sigma: float) -> np.ndarray:
    """E[(X − z)⁺] for X ~ N(mu, sigma²)."""
    d = mu - z
    if sigma == 0:
        return np.maximum(d, 0.0)
    s = d / sigma
    return d * ndtr(s) + sigma * np.exp(-0.5 * s * s) / np.sqrt(2 * np.pi)


def _interp_window(mu: np.ndarray, nodes: np.ndarray, sigma: float) -> Factor:
    n = len(nodes)
    lo = np.clip(np.searchsorted(nodes, mu - TAIL_SIGMAS * sigma, side="right") - 1, 0, n - 1)
    hi = np.clip(np.searchsorted(nodes, mu + TAIL_SIGMAS * sigma, side="left"), 0, n - 1)
    hi = np.maximum(hi, lo)
    cnt = hi - lo + 1
    K = int(cnt.max())
    # S_k = E[clip((X − x_{lo+k}) / h, 0, 1)] over the window's K − 1 cells (0 past its end),
    # from the ramp means at the window's nodes (clamped to the last node)
    at = [np.minimum(lo + k, n - 1) for k in range(K)]
    ramp = [_ramp_mean(mu, nodes[a], sigma) for a in at]
    S = np.zeros(mu.shape + (K,))
    for k in range(K - 1):
        inside = k < cnt - 1
        h = np.where(inside, nodes[at[k + 1]] - nodes[at[k]], 1.0)
        S[..., k] = np.where(inside, (ramp[k] - ramp[k + 1]) / h, 0.0)
    w = np.empty_like(S)
    w[..., 0] = 1.0 - S[..., 0]
    w[..., 1:] = S[..., :-1] - S[..., 1:]
    w = np.maximum(w, 0.0)                                        # rounding in the tails
    w /= w.sum(axis=-1, keepdims=True)
    return Factor(lo.astype(np.int32), cnt.astype(np.int32), w)


def _gaussian_window(mu: np.ndarray, nodes: np.ndarray, sigma: float) -> Factor:
    n = len(nodes)
    ext = np.concatenate([[2 * nodes[0] - nodes[1]], nodes, [2 * nodes[-1] - nodes[-2]]])
    cand = nearest_index(nodes, mu)[..., None] + np.arange(-1, 2)   # node indices j−1, j, j+1
    d = ext[cand + 1] - mu[..., None]
    if sigma == 0:
        raw = (np.arange(-1, 2) == 0) * np.ones_like(d)
    else:
        logw = -0.5 * (d / sigma) ** 2
        raw = np.exp(logw - logw.max(axis=-1, keepdims=True))
    raw /= raw.sum(axis=-1, keepdims=True)
    idx = np.clip(cand, 0, n - 1)
    lo = idx[..., 0]
    off = idx - lo[..., None]
    w = np.zeros(mu.shape + (3,))
    for k in range(3):
        for o in range(3):
            w[..., o] += np.where(off[..., k] == o, raw[..., k], 0.0)
    cnt = off[..., 2] + 1
    return Factor(lo.astype(np.int32), cnt.astype(np.int32), w)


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


def axis_weights(mu: np.ndarray, nodes: np.ndarray, sigma: float, scheme: str, period: float | None = None) -> Factor:
    """Transition factor of one axis for means ``mu`` (any shape) over increasing ``nodes``.

    With ``period`` (θ̃: uniform nodes covering one period, mu in [nodes[0], nodes[0] + period))
    windows wrap and ``lo`` is taken modulo len(nodes).
    """
    mu = np.asarray(mu, dtype=float)
    window = _gaussian_window if scheme == "gaussian" else _interp_window
    if period is None:
        return window(mu, nodes, sigma)
    n = len(nodes)
    ext = np.concatenate([nodes - period, nodes, nodes + period])
    ax = window(mu, ext, sigma)
    if ax.cnt.max() > n:
        raise ConfigError("sigma", f"θ noise {sigma} rad spans more than the whole θ̃ grid")
    return Factor(((ax.lo % n).astype(np.int32)), ax.cnt, ax.w)


def window_bound(nodes: np.ndarray, sigma: float, scheme: str, period: float | None = None) -> int:
    """An upper bound, for any means, on the window length K that :func:`axis_weights` gives
    over ``nodes`` (its arguments): 3 for "gaussian"; for "interp" the most nodes within
    2·TAIL_SIGMAS·σ above one node, plus the two that bracket the window, at most len(nodes)."""
    if scheme == "gaussian":
        return 3
    ext = np.concatenate([nodes - period, nodes, nodes + period]) if period is not None else nodes
    within = np.searchsorted(ext, ext + 2 * TAIL_SIGMAS * sigma, side="right") - np.arange(len(ext))
    return int(min(len(nodes), within.max() + 2))


def _pad(parts: list[Factor]) -> Factor:
    K = max(p.w.shape[-1] for p in parts)
    w = np.zeros((len(parts),) + parts[0].w.shape[:-1] + (K,))
    for t, p in enumerate(parts):
        w[t, ..., :p.w.shape[-1]] = p.w
    return Factor(np.stack([p.lo for p in parts]), np.stack([p.cnt for p in parts]), w)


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
    """The ``margin="auto"`` value (m): √(R² + (v_max·Δ)²/4) − R + 1.5·σ_pos, R the least
    radius of curvature of the obstacles grown by the robot's radius (a disc's radius, a
    box's corner: the robot's radius), Δ = dt, σ_pos the larger position noise σ. The first
    term is the chord's dip: a full step whose two ends lie outside R + that dip keeps its
    segment outside R; the second is 1.5 σ of one-step noise, what a one-step lookahead
    controller must absorb. No obstacles: the noise term only."""
    step = scenario.v_max * scenario.dt
    noise = 1.5 * float(max(scenario.sigma[0], scenario.sigma[1]))
    if not scenario.obstacles:
        return noise
    r = min(o.corner_radius + scenario.robot_radius for o in scenario.obstacles)
    return float(np.sqrt(r ** 2 + step ** 2 / 4) - r) + noise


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

    def factors(t: int) -> tuple[Factor, Factor, Factor]:
        # from p̃ = 0: the shifts do not depend on p̃
        shift, heading = separable_means(e0, v, om, ref[t], r_next[t], scenario.dt, scenario.model)  # (na, P, 2), (na, nω)
        return (axis_weights(shift[..., 0, None] + xn, xn, sx, scheme),
                axis_weights(shift[..., 1, None] + yn, yn, sy, scheme),
                axis_weights(heading, th_nodes, st, scheme, period=2 * np.pi))

    with ThreadPoolExecutor(os.cpu_count()) as pool:        # NumPy's loops release the GIL
        xs, ys, ths = zip(*pool.map(factors, range(scenario.period_steps)))
    E = np.stack(np.broadcast_arrays(xn[None, :, None], yn[None, None, :], th_nodes[:, None, None]), axis=-1)
    U = np.stack(np.meshgrid(v, om, indexing="ij"), axis=-1)
    P = np.stack(np.broadcast_arrays(xn[None, :, None], yn[None, None, :]), axis=-1) + ref[:, None, None, :2]
    hit = unsafe_positions(scenario, P, margin)
    sc_cost, u_cost = state_cost(E, weights), control_cost(U, weights)
    if collision_penalty == "auto":
        collision_penalty = auto_penalty(sc_cost, u_cost, weights.gamma)
    return Model(grid, scheme, weights.gamma, _pad(xs), _pad(ys), _pad(ths), sc_cost,
                 collision_penalty * hit.astype(float), u_cost, v, om,
                 position_factors(len(v), len(om), scenario.model))
