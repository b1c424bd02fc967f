"""The GPI controller: solve (or load) the policy, then look it up online."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...dynamics import to_error
from ...problem import control_cost, escape_direction, segment_clearance, segment_risk
from ...scenario import Scenario
from ..base import Controller
from ..settings import risk_level
from .grid import nearest_index
from .lookahead import Lookahead
from .model import auto_margin, off_grid_cost, off_grid_weight, position_factors, separable_means
from .windows import axis_weights
from .settings import GPISettings
from .solve import solve_policy


class GPI(Controller):
    """Generalized policy iteration on a grid (docs/problem.md §4), used online by table
    lookup or a one-step lookahead. Options: :class:`GPISettings` (flat keyword options,
    e.g. ``GPI(sc, grid="fine", lookup="nearest")``); the solve happens here (or the
    policy is loaded from the cache), see :func:`solve_policy`, after the memory of the
    solve, the policy table and the lookahead is estimated (refused with a ConfigError
    naming ``grid`` where the machine cannot hold it).

    ``solution`` is the solved :class:`Solution` (its ``stats`` say how it was solved);
    ``control_costs`` (lookahead_nv, lookahead_nomega) the uᵀRu of the lookahead controls;
    ``exact_steps`` counts the lookahead steps the fused kernel left to the NumPy path.
    """

    name = "gpi"
    statuses = ("ok", "over_risk")
    settings_type = GPISettings
    tuning_space: dict[str, tuple[str, float, float]] = {}

    @classmethod
    def resolved_options(cls, scenario: Scenario, settings: GPISettings) -> dict[str, Any]:
        """The risk ε, the penalty's margin (m) and the weights on ``scenario``."""
        s = settings.solver
        return {"risk": risk_level(scenario, settings.risk), "weights": s.weights or scenario.weights,
                "margin": auto_margin(scenario) if s.margin == "auto" else s.margin}

    def __init__(self, scenario: Scenario, settings: GPISettings | None = None, **options: Any) -> None:
        s = self.settings = GPISettings.make(settings, scenario, **options)
        super().__init__(scenario, s.solver.weights)
        self.solution = solve_policy(scenario, s.solver, cache=s.cache, progress=s.progress, controller=self.name)
        stats = self.solution.stats
        self.build_time_s = float(stats.time_s.load if stats.cache == "hit" else stats.time_s.solve)
        g = self.solution.grid
        self._nodes = (g.x_nodes, g.y_nodes, g.theta_nodes)
        self._table = self.solution.controls()
        self._v, self._om = g.lookahead_controls(scenario)
        self._pos = position_factors(len(self._v), len(self._om), scenario.model)
        self.control_costs = control_cost(np.stack(np.meshgrid(self._v, self._om, indexing="ij"), axis=-1),
                                          self.weights)
        self.risk = risk_level(scenario, s.risk)
        self._look = Lookahead(scenario, self.solution.V, self._nodes, self._v, self._om, self._pos,
                               self.control_costs, self.weights, self.risk)
        self.exact_steps = 0
        if s.lookup == "lookahead":
            self._look.warm_up()

    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        sc, x, look = self.scenario, np.asarray(state, dtype=float), self._look
        if self.settings.lookup == "nearest":
            return self._table[(t % sc.period_steps,) + self.node(to_error(x, sc.ref(t)))].copy()
        e = None if look.fast_risk or self.risk is None else to_error(x, sc.ref(t))
        u = look.choose(t, x, None if e is None else self._position_risks(t, e))
        if u < 0:
            self.exact_steps += 1
            u = self._exact_choice(t, to_error(x, sc.ref(t)) if e is None else e)
        elif self.risk is not None:
            self.status = "ok"
        k, l = divmod(u, len(self._om))
        return np.array([self._v[k], self._om[l]])

    def _exact_choice(self, t: int, e: np.ndarray) -> int:
        """The lookahead's flat control index by the NumPy path (:meth:`_reference_q`,
        :meth:`step_risks`), for the steps the fused kernel leaves undecided."""
        means = self.successor_means(t, e)
        q = self._reference_q(t, e, means)
        if self.risk is not None:
            risk = self.step_risks(t, e, means)
            safe = risk <= self.risk
            self.status = "ok" if safe.any() else "over_risk"
            q = np.where(safe, q, np.inf) if safe.any() else self._escape(t, means, risk)
        return int(np.argmin(q))

    def _escape(self, t: int, means: tuple, risk: np.ndarray) -> np.ndarray:
        """Where no control is within ε: a score (lookahead_nv, lookahead_nomega) least at
        the least risky controls; among those (all of them where p is inside an obstacle,
        each risk 1) at the ones whose mean successor is clearest; and among those at the
        one whose mean heading then points most directly away from the nearest obstacle or
        side (a turn in place, whose end is the same for every ω, turns away from it)."""
        sc, pos = self.scenario, self._pos
        q = means[0] + sc.ref(t + 1)[:2]
        clear = np.where(risk <= risk.min(), segment_clearance(sc, q, q)[pos], -np.inf)
        tied = clear >= clear.max()
        heading = means[1] + sc.ref(t + 1)[2]
        facing = np.full(risk.shape, -np.inf)
        for c in np.unique(pos[tied]):
            away = escape_direction(sc, q[c])
            k, l = np.nonzero(tied & (pos == c))
            facing[k, l] = away[0] * np.cos(heading[l]) + away[1] * np.sin(heading[l])
        return -facing

    def node(self, e: np.ndarray) -> tuple[int, int, int]:
        """Nearest grid node (θ̃ index, p̃x index, p̃y index) of an error state e (3,)."""
        xn, yn, thn = self._nodes
        a = int(round((e[2] + math.pi) / (2 * math.pi) * len(thn))) % len(thn)
        return a, int(nearest_index(xn, e[0])), int(nearest_index(yn, e[1]))

    def successor_means(self, t: int, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean successors of error state e (3,) at t under the lookahead controls, as
        :func:`~trajtrack.controllers.gpi.model.separable_means` splits them: positions
        (P', 2), headings (lookahead_nomega,)."""
        sc = self.scenario
        return separable_means(e, self._v, self._om, sc.ref(t), sc.ref(t + 1), sc.dt, sc.model)

    def q_values(self, t: int, e: np.ndarray) -> np.ndarray:
        """Lookahead Q(u) = uᵀRu + γ E V_{t+1}(e'(u) + w), shape (lookahead_nv, lookahead_nomega);
        V_{t+1} is interpolated multilinearly and the expectation over w is exact for the
        interpolant (the "interp" factors at the continuous mean); off the grid V is
        extended by :func:`~.model.off_grid_cost` at the mean. By the fused kernel
        (:class:`~trajtrack.controllers.gpi.lookahead.Lookahead`)."""
        return self._look.q_values(t, np.asarray(e, dtype=float))

    def _reference_q(self, t: int, e: np.ndarray, means: tuple) -> np.ndarray:
        """:meth:`q_values` by NumPy from :meth:`successor_means` ``means``."""
        sc = self.scenario
        V = self.solution.V[(t + 1) % sc.period_steps]
        na, nx, ny = V.shape
        xn, yn, thn = self._nodes
        mx, mth = means   # (P', 2), (nω',)
        sx, sy, st = sc.sigma
        X = axis_weights(mx[:, 0], xn, sx, "interp")
        Y = axis_weights(mx[:, 1], yn, sy, "interp")
        TH = axis_weights(mth, thn, st, "interp", period=2 * math.pi)
        ix = np.minimum(X.lo[:, None] + np.arange(X.w.shape[1]), nx - 1)
        iy = np.minimum(Y.lo[:, None] + np.arange(Y.w.shape[1]), ny - 1)
        A = np.einsum("avij,vi,vj->va", V[:, ix[:, :, None], iy[:, None, :]], X.w, Y.w)   # (P', na)
        ia = (TH.lo[:, None] + np.arange(TH.w.shape[1])) % na
        EV = np.einsum("vlk,lk->vl", A[self._pos[:, :, None], ia[None, :, :]], TH.w)
        beyond = off_grid_cost(mx, xn, yn, off_grid_weight(self.weights))[self._pos]
        return self.control_costs + self.weights.gamma * (EV + beyond)

    def step_risks(self, t: int, e: np.ndarray, means: tuple | None = None) -> np.ndarray:
        """For each lookahead control, a bound on the chance that the step from error state
        e (3,) at t is unsafe, its segment meeting an obstacle or leaving the workspace
        (:func:`~trajtrack.problem.segment_risk`), shape (lookahead_nv, lookahead_nomega)."""
        return self._position_risks(t, e, means)[self._pos]

    def _position_risks(self, t: int, e: np.ndarray, means: tuple | None = None) -> np.ndarray:
        """:meth:`step_risks` per position factor, (P',)."""
        sc = self.scenario
        mx, _ = means or self.successor_means(t, e)
        return segment_risk(sc, e[:2] + sc.ref(t)[:2], mx + sc.ref(t + 1)[:2], max(sc.sigma[0], sc.sigma[1]))
