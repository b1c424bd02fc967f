"""Receding-horizon certainty-equivalent control (CEC, docs/problem.md §4) with CasADi.

The noise-free T-step problem is a multiple-shooting NLP built once (SX, exact Hessian)
and solved every step with fatrop or ipopt, warm-started from the previous solution
shifted one step. A failed solve is retried with the other solver, then replaced by the
previous plan shifted one step, then by a safe control (stop and turn to the reference),
after which the next solve starts cold.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from ..dynamics import MODELS, advance, branch_offset
from ..errors import ConfigError
from ..problem import control_cost, segment_is_clear, segment_risk, state_cost
from ..scenario import Scenario
from .base import Controller, check_scenario
from .cec_nlp import Solver, safe_control, solver_options, stage_rows, variable_bounds
from .cec_design import resolve
from .cec_settings import SOLVERS, CECSettings, check_fits, default_weights
from .compiled import compiled_solvers
from .route import Stage, plan_route
from .settings import default_risk


GUARD_SPEEDS = 21   # speeds the guard checks, v_min to v_max


class Plan(NamedTuple):
    """A predicted plan: states (T+1, 3) x_0..x_T and controls (T, 2) u_0..u_{T-1}."""

    states: np.ndarray
    controls: np.ndarray


class CEC(Controller):
    """CEC tracker: ``ctrl(t, state) -> (v, ω)``; options: :class:`CECSettings`.

    Problem at step t, with x_0 the measured state, r_k = r_{t+k} (headings unwrapped
    around θ_0), e_k = x_k − r_k and ℓ the stage cost of docs/problem.md §3::

        min  Σ_{k<T} γ^k (ℓ(e_k, u_k) + ρ (s_k + s_k²)) + γ^T·w_T·(p̃_Tᵀ Q p̃_T + q h(θ̃_T))
        s.t. x_{k+1} = F(x_k, u_k) (the noise-free step of the scenario's kinematic model,
             ``scenario.model``: Euler, or exact for the exact and MuJoCo plants),
             u_k ∈ U, s_k ≥ 0,
             ‖p_{k+1} − c_i‖ ≥ r_i + ρ_robot + margin − s_k  for every obstacle disc i
             (ρ_robot the scenario's robot radius),
             ‖p_{k+1} + L·(cos θ_{k+1}, sin θ_{k+1}) − c_i‖ ≥ r_i + margin − s_k (the nose,
             L = ``nose``: the robot may not wait at the margin facing a disc),
             p_{k+1} inside the workspace shrunk by margin, up to s_k.

    The terminal weight w_T stands in for the discounted tail Σ_{k≥T} γ^k ℓ. Constraints
    on x_{k+1} are written through F(x_k, u_k), so every row lives in one stage (fatrop's
    structure); variables are stage-ordered (x_0, u_0, s_0, x_1, …, x_T). The slack s_k
    (m; m² in the squared form) keeps the NLP feasible after noise pushes the robot into
    the margin; its exact L1 penalty keeps it zero whenever the hard problem is feasible.
    With ``restart``, a solution that uses slack is re-solved once from a neutral guess
    and replaced when that is slack-free and cheaper.

    ``design`` is the :class:`~trajtrack.controllers.cec_design.CECDesign` its options
    resolve to (the margins, the nose, whether a route is tracked). Where it says so, r is
    the route (``route``, (P, 3) over one period, None: the reference;
    :mod:`trajtrack.controllers.route`). After each call, ``status`` is one of ``statuses``; ``plan`` is the last solved
    :class:`Plan` (None before the first); ``n_builds`` counts NLP constructions;
    ``build_time_s`` is the first construction's time (s, with the first compile);
    ``compiled`` whether the primary solver runs on compiled code (reported in metrics.json);
    ``objective(w, p)`` is the
    NLP's objective as a CasADi function of the variables and parameters.
    """

    name = "cec"
    statuses = ("ok", "retried", "capped", "guarded", "fallback_plan", "fallback_safe")
    settings_type = CECSettings
    tuning_space = {"horizon": ("randint", 5, 21)}

    def __init__(self, scenario: Scenario, settings: CECSettings | None = None, **options: Any) -> None:
        scenario = check_scenario(scenario)
        s = self.settings = CECSettings.make(settings, scenario, **options)
        check_fits(scenario, s)
        super().__init__(scenario, self._weights(scenario, s))
        T = s.horizon
        self._nu = 3 if s.soft else 2              # (v, ω[, s]) per stage
        self._ns = 3 + self._nu                    # variables per stage
        self._n = T * self._ns + 3                 # all variables
        P = scenario.period_steps
        reps = -(-(P + T + 1) // P)
        d = self.design = resolve(scenario, s)
        self.route = self._plan_route()
        table = np.tile(d.planned if self.route is None else self.route, (reps, 1))[:P + T + 1].copy()
        table[:, 2] = np.unwrap(table[:, 2])       # continuous headings along any window
        self._table = table
        self._guard_speeds = np.linspace(scenario.v_min, scenario.v_max, GUARD_SPEEDS)
        self.n_builds = 0
        t0 = time.perf_counter()
        self._build()
        self.build_time_s = time.perf_counter() - t0
        self.reset()

    def _plan_route(self) -> np.ndarray | None:
        """The route (P, 3) tracked instead of the planned reference where the design says so,
        keeping each disc's and wall's largest margin; None: the reference."""
        s, sc, d = self.settings, self.scenario, self.design
        if not d.routed:
            return None
        route = plan_route(sc, d.planned, d.margins.max(axis=1), self._route_stage(), d.route_speed)
        if route is None:
            why = f"no free route along the reference keeps the plan's margins (up to {d.margins.max():.3f} m)"
            if s.route is True:
                raise ConfigError("route", why)
            warnings.warn(f"CEC: {why}; tracking the reference", stacklevel=3)
        return route

    def _route_stage(self) -> Stage:
        """A stage of the route's NLP, ``stage(x, u, r)``: this CEC's, at each disc's and
        wall's largest margin, without slack or risk cost; its cost ℓ(x − r, u) in the
        controller's weights."""
        s, sc = dataclasses.replace(self.settings, soft=False, risk_weight=0.0), self.scenario
        d = self.design
        tube = d.margins.max(axis=1, keepdims=True)

        def stage(x: ca.SX, u: ca.SX, r: ca.DM) -> tuple[ca.SX, list, ca.SX]:
            nxt, rows, _ = stage_rows(s, sc, d.nose_length, d.nose_speed, 1.0, 0, x, u, tube,
                                      tube[:len(sc.obstacles)])
            return nxt, rows, state_cost(x - r, self.weights, ca.cos) + control_cost(u, self.weights)

        return stage

    def parameters(self, state: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """The NLP's parameters: x_0, the reference window (T+1, 3), the margin tables."""
        d = self.design
        return np.concatenate([state, np.ravel(ref), d.margins.ravel(order="F"), d.mid_margins.ravel(order="F")])

    def reference_window(self, t: int) -> np.ndarray:
        """The planned reference r_{t+k−lag} (or the route), k = 0..T, (T+1, 3), headings
        continuous."""
        k = t % self.scenario.period_steps
        return self._table[k:k + self.settings.horizon + 1].copy()

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        """Build the NLP and its solvers (the primary and, with ``retry``, the other)."""
        s, wt, T = self.settings, self.weights, self.settings.horizon
        X = [ca.SX.sym(f"x{k}", 3) for k in range(T + 1)]
        U = [ca.SX.sym(f"u{k}", self._nu) for k in range(T)]
        x_init = ca.SX.sym("x_init", 3)
        ref = ca.SX.sym("r", 3, T + 1)             # reference window, column k = r_{t+k}
        nd = len(self.scenario.obstacles)
        M = ca.SX.sym("margin", nd + 4, T)         # margins (m): discs then walls × stages
        MM = ca.SX.sym("mid_margin", nd, T)        # midpoint margins (m)
        J, rows, lbg, ubg, eq, variables = 0, [X[0] - x_init], [0.0] * 3, [0.0] * 3, [True] * 3, []
        for k in range(T):
            x, u = X[k], U[k]
            variables += [x, u]
            nxt, path, risk = stage_rows(s, self.scenario, self.design.nose_length, self.design.nose_speed,
                                         float(self.design.risk_spreads[k]), k, x, u, M, MM)
            rows += [X[k + 1] - nxt, *path]        # fatrop: the gap first, then the path rows
            if k == 0:
                first = ca.vertcat(*rows[1:])      # stage 0's gap and path rows
            lbg += [0.0] * (3 + len(path))
            ubg += [0.0] * 3 + [math.inf] * len(path)
            eq += [True] * 3 + [False] * len(path)
            slack = u[2] if s.soft else 0
            J += wt.gamma ** k * (state_cost(x - ref[:, k], wt, ca.cos) + control_cost(u, wt) + risk
                                  + s.slack_weight * (slack + s.slack_quad * slack * slack))
        variables.append(X[T])
        w, p = ca.vertcat(*variables), ca.vertcat(x_init, ca.vec(ref), ca.vec(M), ca.vec(MM))
        self._first_rows = ca.Function("first_rows", [w, p], [first])
        self._n_p = p.numel()
        nlp = self._nlp(w, p, J, ca.vertcat(*rows), X[T] - ref[:, T])
        self.objective = ca.Function("objective", [nlp["x"], nlp["p"]], [nlp["f"]])
        lbx, ubx = variable_bounds(self.scenario, T, self._ns, s.soft)
        # the nlpsol bounds lbx, ubx, lbg, ubg, shared by the solvers (the guard bounds v_0 in lbx, ubx)
        self._bounds = [lbx, ubx, np.array(lbg, dtype=float), np.array(ubg, dtype=float)]
        names = [s.solver] + ([n for n in SOLVERS if n != s.solver] if s.retry else [])
        caps = [s.max_iter, s.retry_max_iter]
        expand = isinstance(nlp["x"], ca.SX)
        options = [solver_options(n, cap, eq, expand) for n, cap in zip(names, caps)]
        functions = [ca.nlpsol(f"cec_{n}", n, nlp, opts) for n, opts in zip(names, options)]
        self.compiled = False
        if expand and self.design.compiled:
            built = compiled_solvers(functions, names, options, strict=s.compiled is True)
            self.compiled = built[0] is not functions[0]
            functions = built
        self._solvers = [Solver(f, self._bounds) for f in functions]
        self.n_builds += 1

    def _nlp(self, w: ca.SX, p: ca.SX, J: ca.SX, g: ca.SX, e_T: ca.SX) -> dict[str, Any]:
        """The nlpsol problem from the variables w, parameters p, the stages' cost J, the rows g
        and the terminal error e_T = x_T − r_T (3,): here J plus the terminal guess
        γ^T·w_T·(p̃_Tᵀ Q p̃_T + q h(θ̃_T)). A subclass may replace the tail (and add parameters,
        see :meth:`tail_parameters`)."""
        J = J + self.weights.gamma ** self.settings.horizon * self._terminal_guess(e_T)
        return {"x": w, "p": p, "f": J, "g": g}

    def _terminal_guess(self, e_T: Any) -> Any:
        """w_T·(p̃_Tᵀ Q p̃_T + q h(θ̃_T)) of the terminal error e_T (3,), SX or MX."""
        return self.settings.terminal_weight * state_cost(e_T, self.weights, ca.cos)

    def tail_parameters(self, t: int) -> np.ndarray:
        """Parameters of the terminal cost at step t, after :meth:`parameters` (none here)."""
        return np.empty(0)

    # ------------------------------------------------------------------ run
    def reset(self) -> None:
        """Forget the warm start and the plan."""
        super().reset()
        self._guess: np.ndarray | None = None
        self._age = 0                              # steps since the last successful solve
        self.plan: Plan | None = None

    def _stage_guess(self, state: np.ndarray, v: float, omega: float, slack: float) -> np.ndarray:
        """Every x_k = state, controls (v, ω), slack as given: a guess of all variables."""
        stage = np.concatenate([state, [v, omega], [slack] * (self._nu - 2)])
        return np.tile(stage, self.settings.horizon + 1)[:self._n]

    def _shifted_guess(self, state: np.ndarray) -> np.ndarray:
        """The stored solution shifted one stage, its last stage rolled forward, x_0 = state.

        Without one (cold start): every x_k = state, controls mid-range, slack 0.5 m².
        """
        ns, n, sc = self._ns, self._n, self.scenario
        if self._guess is None:
            mid = 0.5 * (sc.u_min + sc.u_max)
            return self._stage_guess(state, mid[0], mid[1], 0.5)
        old = self._guess
        g = np.empty(n)
        g[:n - ns] = old[ns:]
        x_last, u_last = old[n - 3:], old[n - 3 - self._nu:n - 3]
        g[n - ns:n - 3] = u_last
        g[n - 3:] = advance(x_last, u_last[:2], sc.dt, sc.model)
        theta = g[2::ns]
        theta -= branch_offset(theta[0], state[2])
        g[:3] = state
        return g

    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        if self.settings.rebuild_every_step:
            self._build()
        state = np.asarray(state, dtype=float)
        ref = self.reference_window(t)
        if not np.all(np.isfinite(state)):        # nothing to plan from: stand still
            self.status = "fallback_safe"
            return safe_control(self.scenario, state, ref[0])
        ref[:, 2] -= branch_offset(ref[0, 2], state[2])
        guess = self._shifted_guess(state)
        p = np.concatenate([self.parameters(state, ref), self.tail_parameters(t)])
        for i, solver in enumerate(self._solvers):
            self._capped, self._iterate = False, None
            sol = self._solve(solver, guess, p)
            if sol is None and i == 0 and self._iterate is not None and self.settings.resume:
                sol = self._solve(solver, self._iterate, p)   # stopped at its cap: go on once
            if sol is not None and self.settings.restart and self._max_slack(sol[0]) > 1e-6:
                # the warm start may have led into a penalised local minimum cutting into the
                # margin: solve once more from a neutral guess, keep that if clean and cheaper
                alt = self._solve(solver, self._restart_guess(state), p)
                if alt is not None and alt[1] < sol[1] and self._max_slack(alt[0]) <= 1e-6:
                    sol = alt
            if sol is not None:
                self.status = "capped" if self._capped else ("ok" if i == 0 else "retried")
                self._accept(self._guarded(solver, state, p, sol))
                return self.plan.controls[0].copy()
        return self._fallback(state, ref[0], guess)

    def _window(self, state: np.ndarray, u: np.ndarray) -> tuple[float, float] | None:
        """The guard (option ``guard`` κ): None unless the noise-free first step under
        u = (v, ω) meets a disc or leaves the workspace, else the window of speeds
        [v_lo, v_hi] (m/s) it must keep to. A speed's risk is the bound of
        :func:`~trajtrack.problem.segment_risk` on its segment to the noise-free successor
        (ω kept, σ the position noise); allowed are those within max(ε, κ·least) (None if
        that takes in u's own); the window is the run of allowed grid speeds nearest v,
        widened by half a grid step."""
        sc, v = self.scenario, self._guard_speeds
        if not self.settings.guard:
            return None
        dx, dy, _ = MODELS[sc.model](float(state[2]), float(u[0]), float(u[1]), sc.dt, math.cos, math.sin)
        if segment_is_clear(sc, (state[0], state[1]), (state[0] + dx, state[1] + dy)):
            return None
        speeds = np.append(v, u[0])
        q = advance(np.broadcast_to(state, (len(speeds), 3)), np.stack([speeds, np.full_like(speeds, u[1])], axis=1),
                    sc.dt, sc.model)[:, :2]
        r = segment_risk(sc, state[:2], q, float(max(sc.sigma[:2])))
        limit = max(self.design.risk or default_risk(sc), self.settings.guard * r[:-1].min())
        if r[-1] <= limit:
            return None
        ok = np.flatnonzero(r[:-1] <= limit)
        runs = np.split(ok, np.flatnonzero(np.diff(ok) > 1) + 1)
        run = min(runs, key=lambda run: np.abs(v[run] - u[0]).min())
        h = 0.5 * (v[1] - v[0])     # never lb = ub: fatrop falls back to its default options after a fixed variable
        return float(max(v[run[0]] - h, sc.v_min)), float(min(v[run[-1]] + h, sc.v_max))

    def _guarded(self, solver: Solver, state: np.ndarray, p: np.ndarray, sol: tuple[np.ndarray, float]) -> np.ndarray:
        """The solution, or, where its first step is riskier than the guard allows, the solve
        again with v_0 bounded to the guard's window (status "guarded"); should that fail, the
        solution with v_0 clipped into the window. A bound of its own, not a row the stage's
        shared slack could buy through: a plan that stood by a disc may not cut its chord
        through it."""
        w = sol[0]
        window = self._window(state, w[3:5])
        if window is None:
            return w
        self.status = "guarded"
        w = w.copy()
        w[3] = min(max(w[3], window[0]), window[1])
        lbx, ubx = self._bounds[0], self._bounds[1]
        lbx[3], ubx[3] = window
        try:
            again = self._solve(solver, w, p)
        finally:
            lbx[3], ubx[3] = self.scenario.v_min, self.scenario.v_max
        return w if again is None else again[0]

    def _fallback(self, state: np.ndarray, ref: np.ndarray, guess: np.ndarray) -> np.ndarray:
        """No solver succeeded: the previous plan shifted one more step (its speed within the
        guard's window), else a safe control, after which the next solve starts cold (a plan
        the robot has left, shifted on, kept every later solve failing)."""
        if self.plan is not None and self._age + 1 < self.settings.horizon:
            self._age += 1
            self._guess = guess
            self.status = "fallback_plan"
            u = self.plan.controls[self._age].copy()
            window = self._window(state, u)
            if window is not None:
                u[0] = min(max(u[0], window[0]), window[1])
            return u
        self.status = "fallback_safe"
        self._guess = None
        return safe_control(self.scenario, state, ref)

    def _max_slack(self, w: np.ndarray) -> float:
        return float(np.max(w[5:self.settings.horizon * self._ns:self._ns])) if self.settings.soft else 0.0

    def _restart_guess(self, state: np.ndarray) -> np.ndarray:
        """Every x_k = state, v mid-range, ω and slack 0 (v = 0 could stall at the bound v = 0;
        the cold start's slack could settle inside the margin)."""
        sc = self.scenario
        return self._stage_guess(state, 0.5 * (sc.u_min[0] + sc.u_max[0]), 0.0, 0.0)

    def _solve(self, solver: Solver, guess: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float] | None:
        """One solve: (solution, objective), or None on failure."""
        w, f, converged = solver(guess, p)
        if not (np.all(np.isfinite(w)) and math.isfinite(f)):
            return None
        if not converged:
            self._iterate = w
            if not (self.settings.accept_clear and self._first_step_clear(w, p)):
                return None
            self._capped = True
        return w, f

    def _first_step_clear(self, w: np.ndarray, p: np.ndarray) -> bool:
        """Whether an unconverged iterate's first step can be used: x_1 = F(x_0, u_0) (gap
        ≤ 1e-6 m), every stage-0 row clear with its margin, no slack."""
        rows = self._first_rows(w, p[:self._n_p]).full().ravel()
        slack = w[5] if self.settings.soft else 0.0
        return bool(np.all(np.abs(rows[:3]) <= 1e-6) and np.all(rows[3:] >= -1e-6) and slack <= 1e-6
                    and abs(w[0:3] - p[:3]).max() <= 1e-6)

    @classmethod
    def resolved_options(cls, scenario: Scenario, settings: CECSettings) -> dict[str, Any]:
        """The design's values of the options it resolves, and the weights optimised."""
        d = resolve(scenario, settings)
        return {"weights": cls._weights(scenario, settings), "risk": d.risk, "cap_steps": d.cap_steps,
                "nose": d.nose_length, "nose_speed": d.nose_speed, "route": d.routed, "route_speed": d.route_speed,
                "compiled": d.compiled}

    @staticmethod
    def _weights(scenario: Scenario, settings: CECSettings):
        """The weights optimised: the settings', else CEC's default of the scenario's."""
        return settings.weights or default_weights(scenario.weights)

    def report(self) -> dict[str, Any]:
        """Whether the primary solver runs compiled code, and the design."""
        return {"compiled": bool(self.compiled), "design": self.design.to_dict()}

    def _accept(self, w: np.ndarray) -> None:
        ns, T = self._ns, self.settings.horizon
        self._guess = w
        self._age = 0
        stages = w[:T * ns].reshape(T, ns)
        self.plan = Plan(np.concatenate([stages[:, :3], w[None, -3:]]), stages[:, 3:5].copy())
