"""CEC's design: every "auto" of :class:`~trajtrack.controllers.cec_settings.CECSettings`
resolved once for a scenario (the risk, the tube of margins, whether a route is tracked and
at what speed, the nose, the compiled solver), before any NLP is built, and the route it
plans; :func:`strays`, the test of a rehearsal after which CEC may resolve it again on a
route. The design is what ``trajtrack options cec`` prints (the route as the gaps decide
it) and what a run writes under ``design`` in metrics.json.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..bound import lower_bound
from ..errors import ConfigError
from ..problem import control_cost, segment_clearance, state_cost
from ..scenario import Scenario, Weights
from .cec_nlp import stage_rows
from .cec_settings import CAP_STEPS, CECSettings
from .compiled import compile_wanted
from .risk import margins, position_spread, reaction_nose, reaction_steps
from .route import Stage, crosses_closed_gap, plan_route, smooth_gate, start_route
from .settings import risk_level

LOST_CELL = 0.05          # m: the grid of the bound a rehearsal is held to (strays) ...
LOST_CELL_STEPS = 1.6e7   # ... or a coarser one, to keep cells × steps within this (0.13 GB of values)


@dataclass(frozen=True, eq=False)
class CECDesign:
    """A CEC's resolved design for one scenario (units: m, m/s, steps)."""

    planned: np.ndarray
    """The reference states planned along, r(t − lag) over one period, (P, 3)."""
    risk: float | None
    """ε per step and constraint (None: the fixed ``margin``)."""
    cap_steps: int
    """Steps of uncorrected noise in a margin (0: no cap)."""
    routed: bool
    """Whether a free route is tracked instead of the reference."""
    z: float
    """Φ⁻¹(1 − ε), or margin/σ_1 with the fixed margin."""
    route_speed: float
    """The route's top speed (m/s)."""
    nose_length: float
    """The nose L (m; 0: none)."""
    nose_speed: float
    """Speed (m/s) at which the nose has shrunk to nothing (0: a fixed nose)."""
    margins: np.ndarray
    """Margins (m) of p_{k+1} and the nose, (obstacles + 4 sides, T)."""
    mid_margins: np.ndarray
    """Margins (m) of each step's midpoint, (obstacles, T)."""
    spreads: np.ndarray
    """σ_k (m) of the tube, (T,)."""
    risk_spreads: np.ndarray
    """σ_k (m) after k + 1 uncorrected steps, for the risk cost, (T,)."""
    compiled: bool
    """Whether the NLP is to be solved on compiled code (a C compiler found)."""

    @property
    def first_margin(self) -> float:
        """The first stage's largest margin m_1 (m)."""
        return float(self.margins[:, 0].max())

    def to_dict(self) -> dict[str, Any]:
        """The design as plain data: the scalars and the margin table's range per stage."""
        return {"risk": self.risk, "z": self.z, "cap_steps": self.cap_steps, "routed": self.routed,
                "route_speed": self.route_speed, "nose_length": self.nose_length, "nose_speed": self.nose_speed,
                "first_margin": self.first_margin, "largest_margin": float(self.margins.max()),
                "compiled": self.compiled}


def planned_reference(scenario: Scenario, lag: float) -> np.ndarray:
    """The reference states r(t − lag) (lag in steps) over one period, (P, 3)."""
    if lag == 0:
        return scenario.reference_table
    return scenario.reference.states((np.arange(scenario.period_steps) - lag) * scenario.dt)


def resolve(scenario: Scenario, s: CECSettings, routed: bool | None = None) -> CECDesign:
    """The design of a CEC with settings ``s`` on ``scenario``: ``cap_steps`` "auto" is
    ``CAP_STEPS`` off a route and the reaction steps on one (a route turns back where the
    closed gap was, at v_min within reach of a disc); the route "auto" where the reference
    crosses a gap the first-stage margin closes (``routed`` True or False: decided); the
    reaction nose and its speed, and the route speed v_max − z·σ_1/Δ, from the tube."""
    planned = planned_reference(scenario, s.lag)
    risk = risk_level(scenario, s.risk)
    lookahead = 0.0 if s.nose == "auto" else s.nose

    def table_for(cap: int):
        return margins(scenario, s.horizon, risk, s.margin, s.margin_base, cap, s.gap_cap, lookahead)

    cap_steps = {None: reaction_steps(scenario), "auto": CAP_STEPS}.get(s.cap_steps, s.cap_steps)
    table = table_for(cap_steps)
    if routed is None:
        routed = s.route is True or (s.route == "auto" and crosses_closed_gap(scenario, planned[:, :2],
                                                                              float(table.stage[:, 0].max())))
    if s.cap_steps == "auto" and routed:
        cap_steps = reaction_steps(scenario)
        table = table_for(cap_steps)
    z = table.z if table.z is not None else s.margin / float(table.spreads[0])
    step_speed = z * float(table.spreads[0]) / scenario.dt     # z·σ_1/Δ (m/s)
    if s.nose_speed != "auto":
        nose_speed = s.nose_speed
    else:                                      # only the reaction nose is gated by speed
        nose_speed = step_speed if s.nose == "auto" else 0.0
    compiled = compile_wanted(s.compiled) and not (s.rebuild_every_step and s.compiled == "auto")
    return CECDesign(
        planned=planned, risk=risk, cap_steps=cap_steps, routed=routed, z=z,
        route_speed=max(scenario.v_min, scenario.v_max - step_speed) if s.route_speed == "auto" else s.route_speed,
        nose_length=reaction_nose(scenario, z) if s.nose == "auto" else s.nose, nose_speed=nose_speed,
        margins=table.stage, mid_margins=table.mid, spreads=table.spreads,
        risk_spreads=position_spread(scenario, np.arange(1, s.horizon + 1)), compiled=compiled)


def strays(scenario: Scenario, d: CECDesign, positions: np.ndarray) -> bool:
    """Whether a run from x_0, ``positions`` (N + 1, 2) p_0..p_N, is lost: it leaves the
    workspace or meets an obstacle between samples, or its mean error over t = 1..N
    exceeds, by more than the first-stage margin m_1 (the deviation the tube itself asks
    for), the noise-free bound (:func:`~trajtrack.bound.lower_bound`, cells of ``LOST_CELL``
    or as coarse as ``LOST_CELL_STEPS`` needs) of an N-step path that keeps m_1: the horizon
    cannot see round what blocks the reference."""
    N = len(positions) - 1
    first = d.first_margin
    if np.any(segment_clearance(scenario, positions[:-1], positions[1:]) < 0):
        return True
    error = float(np.mean(np.linalg.norm(positions[1:] - scenario.ref(np.arange(1, N + 1))[:, :2], axis=1)))
    x0, x1, y0, y1 = scenario.workspace
    cell = max(LOST_CELL, math.sqrt((x1 - x0) * (y1 - y0) * N / LOST_CELL_STEPS))
    return error > lower_bound(scenario.replace(steps=N), margin=first, cell=cell).per_step + first


def plan_design_route(scenario: Scenario, s: CECSettings, d: CECDesign,
                      weights: Weights) -> tuple[np.ndarray, np.ndarray] | None:
    """The route (P, 3) tracked instead of the planned reference where the design says so,
    keeping each obstacle's and side's largest margin, its second start waiting with room to
    turn (each obstacle's first-stage margin plus the nose) over stretches longer than the
    tube's steps (:func:`~trajtrack.controllers.route.plan_route`), and its first period
    (P, 3) from x_0 (:func:`~trajtrack.controllers.route.start_route`, slack at ``s``'s ρ;
    the route itself where that finds none); None: the reference. Where no route exists,
    ``route`` True raises ConfigError naming it; "auto" warns and tracks the reference."""
    if not d.routed:
        return None
    stage = _route_stage(scenario, s, d, weights)
    route = plan_route(scenario, d.planned, d.margins.max(axis=1), stage,
                       d.route_speed, room=d.margins[:len(scenario.obstacles), 0] + d.nose_length,
                       tube_steps=d.cap_steps or d.margins.shape[1])
    if route is None:
        why = f"no free route along the reference keeps the plan's margins (up to {d.margins.max():.3f} m)"
        if s.route is True:
            raise ConfigError("route", why)
        warnings.warn(f"CEC: {why}; tracking the reference", stacklevel=3)
        return None
    first = start_route(scenario, d.planned, route, stage, d.route_speed, s.slack_weight)
    if first is None:
        warnings.warn("CEC's route: no path from the start to it converged; tracking it from its own start",
                      stacklevel=3)
        return route, route
    return route, first


def _route_stage(scenario: Scenario, s: CECSettings, d: CECDesign, weights: Weights) -> Stage:
    """A stage of the route's NLP, ``stage(x, u, r)``: CEC's, at each obstacle's and side's
    largest margin, its nose's speed gate smooth, without slack or risk cost; its cost
    ℓ(x − r, u) in ``weights``."""
    s = dataclasses.replace(s, soft=False, risk_weight=0.0)
    tube = d.margins.max(axis=1, keepdims=True)

    def stage(x: ca.SX, u: ca.SX, r: ca.DM) -> tuple[ca.SX, list, ca.SX]:
        nxt, rows, _ = stage_rows(s, scenario, 0, x, u, margins=tube, mid_margins=tube[:len(scenario.obstacles)],
                                  nose=d.nose_length, nose_speed=d.nose_speed, spread=1.0, gate=smooth_gate)
        return nxt, rows, state_cost(x - r, weights, ca.cos) + control_cost(u, weights)

    return stage
