"""CEC's margins from the noise and the geometry: a per-step risk ε becomes a
chance-constraint tube m_k = margin_base + z·σ_k, z = Φ⁻¹(1 − ε), with σ_k the spread of
a point after the uncorrected noise of min(k + 1, cap) steps; a disc's later margins are
capped by its narrowest gap the first stage can pass; and the nose length that makes the
margin depend on the heading comes from the robot's reaction time (it cannot reverse,
v ≥ 0).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.stats import norm

from ..problem import gaps
from ..scenario import Scenario


def position_spread(scenario: Scenario, steps: np.ndarray, lookahead: float = 0.0) -> np.ndarray:
    """Standard deviation (m) of a predicted point after n = ``steps`` noisy steps with no
    correction, along any direction (the larger of σ_x, σ_y): the position random walk
    n·σ_p², plus the heading walk carried by driving at v_max (Σ_{j<n} (j·v_max·Δ·σ_θ)²),
    plus, for a point ``lookahead`` m ahead of the robot, its swing (L·σ_θ)²·n."""
    sx, sy, sth = scenario.sigma
    n = np.asarray(steps, dtype=float)
    drive = (scenario.v_max * scenario.dt * sth) ** 2 * (n - 1) * n * (2 * n - 1) / 6
    return np.sqrt(n * max(sx, sy) ** 2 + drive + n * (lookahead * sth) ** 2)


def reaction_steps(scenario: Scenario) -> int:
    """Steps a robot standing face-on to a disc needs before a step can take it away: it
    cannot reverse (v ≥ 0), so it first turns a quarter turn at the largest |ω|
    (⌈(π/2) / (ω_max·Δ)⌉ steps), then moves one step. The noise meanwhile accumulates
    uncorrected. Default scenario: ⌈1.571 / 0.5⌉ + 1 = 5."""
    om = max(abs(scenario.omega_min), abs(scenario.omega_max))
    if om <= 0:
        return 1 << 30
    return int(math.ceil((math.pi / 2) / (om * scenario.dt) - 1e-9)) + 1


def reaction_nose(scenario: Scenario, z: float) -> float:
    """The nose length L (m) that gives a robot facing a disc the margin of its reaction
    time: the nose p + L·(cos θ, sin θ) kept at the first-stage margin z·σ_1 puts the centre
    L further off when it faces the disc (none when tangent), and z·σ_1 + L = z·σ_n with
    n = :func:`reaction_steps` is the margin the uncorrected turn needs."""
    n = reaction_steps(scenario)
    s1, sn = position_spread(scenario, np.array([1.0, float(n)]))
    return float(z * (sn - s1))


class Margins(NamedTuple):
    """``z`` (None: fixed margin); ``stage`` (obstacles + 4 sides, T) on p_{k+1} and the
    nose; ``mid`` (obstacles, T) on the midpoint of step k; ``spreads`` σ_k (T,) in m."""

    z: float | None
    stage: np.ndarray
    mid: np.ndarray
    spreads: np.ndarray


def margins(scenario: Scenario, horizon: int, risk: float | None, margin: float, margin_base: float = 0.0,
            cap_steps: int = 2, gap_cap: bool = True, lookahead: float = 0.0) -> Margins:
    """The margin table of a CEC of ``horizon`` T: fixed ``margin`` without ``risk``, else
    the tube of the module docstring (cap_steps 0: no cap)."""
    n = np.arange(1, horizon + 1, dtype=float)
    if cap_steps:
        n = np.minimum(n, cap_steps)
    spreads = position_spread(scenario, n, lookahead)
    n_obs = len(scenario.obstacles)
    if risk is None:
        return Margins(None, np.full((n_obs + 4, horizon), margin), np.full((n_obs, horizon), margin), spreads)
    z = float(norm.isf(risk))
    stage = margin_base + z * spreads
    # the midpoint of step k, x_k + ½(F(x_k, u_k) − x_k) + ½w_k, has variance (k + ¼)σ²
    mid = margin_base + z * position_spread(scenario, n - 0.75)
    table, mid_table = np.tile(stage, (n_obs + 4, 1)), np.tile(mid, (n_obs, 1))
    if gap_cap:
        # later stages may not close a gap the first stage can pass: a disc's (a wall's) later
        # margins are capped halfway between the first stage's margin and half its narrowest
        # gap that the first stage keeps open, so the plan keeps at least half the free width
        # the first step has (a zero-width gap stalls the solver); a gap the first stage
        # closes caps nothing (course2026's 5 cm gaps: the tube grows by them)
        half = 0.5 * gaps(scenario, wider_than=2 * stage[0])
        cap = (0.5 * (stage[0] + half))[:, None]
        table[:, 1:] = np.minimum(table[:, 1:], cap)
        mid_table[:, 1:] = np.minimum(mid_table[:, 1:], cap[:n_obs])
    return Margins(z, table, mid_table, spreads)
