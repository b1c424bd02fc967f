"""Receding-horizon certainty-equivalent control (CEC, docs/problem.md §4) with CasADi.

The noise-free T-step problem is a multiple-shooting NLP built once (SX, exact Hessian;
:mod:`~trajtrack.controllers.cec_problem`) and solved every step with fatrop or ipopt,
warm-started from the previous solution shifted one step. Each step runs one chain, every
link of which returns a control and its status or passes: the primary solver (resumed once
at its iteration cap, restarted from a neutral guess where the solution uses slack, its
first step guarded; from a cold guess, the primary at ``cold_max_iter`` instead), the other
solver ("retried"), the primary at ``cold_max_iter`` from a cold guess ("restarted"), the
previous plan shifted one step ("fallback_plan"), a safe control ("fallback_safe", after
which the next solve starts cold).
"""

from __future__ import annotations

import math
import time
from typing import Any, NamedTuple

import numpy as np

from .. import interrupts
from ..dynamics import advance, branch_offset
from ..plants.kinematic import kinematic_plant
from ..problem import motion_noise
from ..scenario import Scenario, Weights
from .base import Controller, check_scenario
from .cec_design import CECDesign, plan_design_route, resolve, strays
from .cec_guard import Guard
from .cec_layout import Layout
from .cec_nlp import Solver, rebound, row_points, safe_control
from .cec_problem import build, weight_values
from .cec_settings import CECSettings, check_fits, default_weights
from .compiled import compile_seconds
from .terminal import QuadraticTerminal, TerminalCost


REHEARSAL_SEED = 0     # the noise seed of the rehearsal that decides a route "auto" (a tuning seed)
REHEARSAL_STEPS = 500  # its most steps (a longer run is rehearsed in part)
NLP_FIELDS = ("_solvers", "_n_warm", "_bounds", "_first_rows", "objective", "_n_p")   # what _build makes


class Plan(NamedTuple):
    """A predicted plan: states (T+1, 3) x_0..x_T and controls (T, 2) u_0..u_{T-1}."""

    states: np.ndarray
    controls: np.ndarray


class CEC(Controller):
    """CEC tracker: ``ctrl(t, state) -> (v, ω)``; options: :class:`CECSettings`; the problem
    it solves at each step: docs/problem.md §4.

    Its NLP: the stage costs ℓ(e_k, u_k) in ``weights``, the slack's exact penalty, the
    kinematics of ``scenario.model``, every obstacle's clearance (grown by the robot's
    radius; also from the nose and the step's midpoint) and the workspace's sides at the
    design's margins, and ``terminal`` (:class:`~trajtrack.controllers.terminal.TerminalCost`,
    default :class:`~trajtrack.controllers.terminal.QuadraticTerminal`) for the tail;
    variables as ``layout`` (:class:`~trajtrack.controllers.cec_layout.Layout`).

    ``design`` is the :class:`~trajtrack.controllers.cec_design.CECDesign` its options
    resolve to (with ``route`` "auto", routed too where a noisy rehearsal of the run is
    lost: :func:`~trajtrack.controllers.cec_design.strays`); ``route`` the route it tracks
    ((P, 3) over one period, None: the reference) and ``route_start`` its first period
    from x_0 ((P, 3), :func:`~trajtrack.controllers.route.start_route`); ``guard`` its
    :class:`~trajtrack.controllers.cec_guard.Guard`. After each call, ``status`` is one of
    ``statuses`` and ``plan`` the last solved :class:`Plan` (None before the first);
    ``n_builds`` counts NLP constructions; ``build_time_s`` is the construction's time (s:
    the route, the rehearsal, the first NLP and its compile); ``compiled`` whether the
    primary solver runs compiled code; ``objective(w, p)`` the NLP's objective as a CasADi
    function of the variables and parameters.
    """

    name = "cec"
    statuses = ("ok", "retried", "capped", "guarded", "restarted", "fallback_plan", "fallback_safe")
    settings_type = CECSettings
    tuning_space = {"horizon": ("randint", 5, 21)}

    def __init__(self, scenario: Scenario, settings: CECSettings | None = None,
                 terminal: TerminalCost | None = None, **options: Any) -> None:
        scenario = check_scenario(scenario)
        s = self.settings = CECSettings.make(settings, scenario, **options)
        check_fits(scenario, s)
        super().__init__(scenario, self.weights_of(scenario, s))
        self.terminal = terminal or QuadraticTerminal()
        self._weight_values = weight_values(self.weights, s.terminal_weight)
        t0, c0 = time.perf_counter(), compile_seconds()
        self._design(resolve(scenario, s))
        self.layout = Layout(s.horizon, row_points(bool(self.design.nose_length), s.midpoint) if s.soft else ())
        self.guard = Guard(scenario, s.guard, self.design.risk, self.design.first_margin)
        self.n_builds = 0
        self._build()
        if s.route == "auto" and not (self.design.routed or s.rebuild_every_step) and scenario.obstacles \
                and self._strays():
            kept = self.design
            self._design(resolve(scenario, s, routed=True))
            if self.route is None:
                self._design(kept)
        self.build_time_s, self.compile_time_s = time.perf_counter() - t0, compile_seconds() - c0
        self.reset()

    def _design(self, d: CECDesign) -> None:
        """Take design ``d``: its route (planned here; None without one) or the planned
        reference, tiled into the table the reference windows are cut from."""
        planned = plan_design_route(self.scenario, self.settings, d, self.weights)
        self.design, (self.route, self.route_start) = d, planned or (None, None)
        T, P = self.settings.horizon, self.scenario.period_steps
        cycle = d.planned if self.route is None else self.route
        self._table = _continuous(np.tile(cycle, (-(-(P + T + 1) // P), 1))[:P + T + 1])
        self._start = None if self.route is None else _continuous(np.vstack([self.route_start, self._table[:T + 1]]))

    def _strays(self) -> bool:
        """Whether a rehearsal, the first min(steps, REHEARSAL_STEPS) steps of a run on the
        planning model with the noise of seed ``REHEARSAL_SEED``, is lost
        (:func:`~trajtrack.controllers.cec_design.strays`), from a reset controller."""
        sc, plant = self.scenario, kinematic_plant(self.scenario)
        self.reset()
        path = [plant.pose]
        for t, w in enumerate(motion_noise(sc, REHEARSAL_SEED, min(sc.steps, REHEARSAL_STEPS))):
            path.append(plant.step(np.clip(self(t, path[-1].copy()), sc.u_min, sc.u_max), w))
            interrupts.check()                     # a Ctrl-C the solver swallowed ends the build
        return strays(sc, self.design, np.array(path)[:, :2])

    @staticmethod
    def weights_of(scenario: Scenario, settings: CECSettings) -> Weights:
        """The weights optimised: the settings', else CEC's default of the scenario's."""
        return settings.weights or default_weights(scenario.weights)

    @classmethod
    def resolved_options(cls, scenario: Scenario, settings: CECSettings) -> dict[str, Any]:
        """The design's values of the options it resolves, and the weights optimised."""
        d = resolve(scenario, settings)
        return {"weights": cls.weights_of(scenario, settings), "risk": d.risk, "cap_steps": d.cap_steps,
                "nose": d.nose_length, "nose_speed": d.nose_speed, "route": d.routed, "route_speed": d.route_speed,
                "compiled": d.compiled}

    def parameters(self, state: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """The NLP's parameters: x_0, the reference window (T+1, 3), the margin tables, the
        cost weights (Q, q, R, w_T)."""
        d = self.design
        return np.concatenate([state, np.ravel(ref), d.margins.ravel(order="F"), d.mid_margins.ravel(order="F"),
                               self._weight_values])

    def reference_window(self, t: int) -> np.ndarray:
        """The planned reference r_{t+k−lag} (or the route, over the first period its path
        from x_0), k = 0..T, (T+1, 3), headings continuous."""
        P, T = self.scenario.period_steps, self.settings.horizon
        if self._start is not None and t < P:
            return self._start[t:t + T + 1].copy()
        k = t % P
        return self._table[k:k + T + 1].copy()

    def _build(self) -> None:
        """Build the NLP and its solvers (:func:`~trajtrack.controllers.cec_problem.build`)."""
        problem = build(self.settings, self.scenario, self.design, self.weights, self.layout, self.terminal)
        self._solvers, self._n_warm, self._bounds = problem.solvers, problem.n_warm, problem.bounds
        self.compiled = problem.compiled
        self._first_rows, self.objective, self._n_p = problem.first_rows, problem.objective, problem.n_p
        self.n_builds += 1

    def __getstate__(self) -> dict[str, Any]:
        """On CasADi's virtual machine pickled without its NLP (a B-spline tail serialises to
        hundreds of MB), which is built again where it is loaded; compiled code as it is,
        its solvers bound where loaded to bounds of their own (which the guard changes in
        place: Ray hands large arrays over read-only)."""
        if self.compiled:
            return self.__dict__
        return {k: v for k, v in self.__dict__.items() if k not in NLP_FIELDS}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if "_solvers" not in state:
            self._build()
            self.n_builds = state["n_builds"]
        else:
            self._solvers, self._bounds = rebound(self._solvers, self._bounds)

    def report(self) -> dict[str, Any]:
        """Whether the primary solver runs compiled code, the build's compile time, the design."""
        return {"compiled": bool(self.compiled), "compile_time_s": self.compile_time_s, "design": self.design.to_dict()}

    # ------------------------------------------------------------------ run
    def reset(self) -> None:
        """Forget the warm start and the plan."""
        super().reset()
        self._guess: np.ndarray | None = None
        self._age = 0                              # steps since the last successful solve
        self.plan: Plan | None = None

    def _shifted_guess(self, state: np.ndarray) -> np.ndarray:
        """The stored solution shifted one stage, its last stage rolled forward, x_0 = state
        (without one, :meth:`_cold_guess`)."""
        if self._guess is None:
            return self._cold_guess(state)
        L, sc = self.layout, self.scenario
        old, T = self._guess, L.horizon
        g = np.empty(L.size)
        g[:L.size - L.stride] = old[L.stride:]
        u_last = old[L.inputs(T - 1)]
        g[L.inputs(T - 1)] = u_last
        g[L.state(T)] = advance(old[L.state(T)], u_last[:2], sc.dt, sc.model)
        theta = g[2::L.stride]
        theta -= branch_offset(theta[0], state[2])
        g[:3] = state
        return g

    def _cold_guess(self, state: np.ndarray) -> np.ndarray:
        """A cold start: every x_k = state, controls mid-range, slacks 0.5 m²."""
        mid = 0.5 * (self.scenario.u_min + self.scenario.u_max)
        return self.layout.uniform(state, mid[0], mid[1], 0.5)

    def _step_parameters(self, t: int, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step t's reference window (T+1, 3), its headings on the branch of ``state``'s, and
        the NLP's parameters there (:meth:`parameters`, then the terminal cost's)."""
        ref = self.reference_window(t)
        ref[:, 2] -= branch_offset(ref[0, 2], state[2])
        return ref, np.concatenate([self.parameters(state, ref), self.terminal.parameters(t)])

    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        if self.settings.rebuild_every_step:
            self._build()
        state = np.asarray(state, dtype=float)
        if not np.all(np.isfinite(state)):        # nothing to plan from: stand still
            self.status = "fallback_safe"
            return safe_control(self.scenario, state, self.reference_window(t)[0])
        ref, p = self._step_parameters(t, state)
        guess = self._shifted_guess(state)
        warm, cold = list(range(self._n_warm)), self._solvers[self._n_warm:]
        if self._guess is None and cold:           # a cold start: the cold solver stands for the primary
            warm[0] = self._n_warm
        chain = [lambda i=i: self._solved(i, state, guess, p) for i in warm]
        if self._guess is not None and cold:
            chain.append(lambda: self._restarted(state, p))
        for link in (*chain, lambda: self._previous_plan(state, guess), lambda: self._safe_stop(state, ref[0])):
            u, status = link()
            if u is not None:
                self.status = status
                return u
        raise AssertionError("the safe stop always gives a control")

    def _solved(self, i: int, state: np.ndarray, guess: np.ndarray, p: np.ndarray) -> tuple[np.ndarray | None, str]:
        """Solver i's link: its solve (the primary's resumed once from where its iteration
        cap stopped it; with ``restart``, one that uses slack solved again from a neutral
        guess and replaced where that converges cheaper with no more slack), then the guard."""
        s, solver = self.settings, self._solvers[i]
        sol, capped, iterate = self._solve(solver, guess, p)
        if sol is None and i == 0 and iterate is not None and s.resume:
            sol, capped, _ = self._solve(solver, iterate, p)
        slack = self._max_slack(sol[0]) if sol is not None and s.restart else 0.0
        if slack > 1e-6:
            alt = self._neutral_solve(i, state, p)
            if alt is not None and alt[1] < sol[1] and self._max_slack(alt[0]) <= slack:
                sol, capped = alt, False
        if sol is None:
            return None, ""
        status = "capped" if capped else ("retried" if 0 < i < self._n_warm else "ok")
        w, guarded = self.guard.guarded(state, sol[0], self.layout, self._bounds,
                                        lambda guess: self._solve(solver, guess, p)[0])
        self._accept(w)
        return self.plan.controls[0].copy(), "guarded" if guarded else status

    def _neutral_solve(self, i: int, state: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float] | None:
        """The first converged solve from :meth:`_restart_guess`, by solver i, then the other
        warm solvers in order: (solution, objective), or None."""
        guess = self._restart_guess(state)
        for j in (i, *(j for j in range(self._n_warm) if j != i)):
            sol, capped, _ = self._solve(self._solvers[j], guess, p)
            if sol is not None and not capped:
                return sol
        return None

    def _restarted(self, state: np.ndarray, p: np.ndarray) -> tuple[np.ndarray | None, str]:
        """The warm solves failed: the cold solver's link from a cold guess (:meth:`_cold_guess`)."""
        u, _ = self._solved(self._n_warm, state, self._cold_guess(state), p)
        return (None, "") if u is None else (u, "restarted")

    def _previous_plan(self, state: np.ndarray, guess: np.ndarray) -> tuple[np.ndarray | None, str]:
        """No solver succeeded: the previous plan shifted one more step, its speed within the
        guard's window, while it lasts."""
        if self.plan is None or self._age + 1 >= self.settings.horizon:
            return None, ""
        self._age += 1
        self._guess = guess
        return self.guard.clip(state, self.plan.controls[self._age].copy()), "fallback_plan"

    def _safe_stop(self, state: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, str]:
        """A safe control, after which the next solve starts cold (a plan the robot has left,
        shifted on, kept every later solve failing)."""
        self._guess = None
        return safe_control(self.scenario, state, ref), "fallback_safe"

    def _max_slack(self, w: np.ndarray) -> float:
        slacks = self.layout.slacks(w)
        return float(np.max(slacks)) if slacks.size else 0.0

    def _restart_guess(self, state: np.ndarray) -> np.ndarray:
        """Every x_k = state, v mid-range, ω and slacks 0 (v = 0 could stall at the bound v = 0;
        the cold start's slack could settle inside the margin)."""
        sc = self.scenario
        return self.layout.uniform(state, 0.5 * (sc.u_min[0] + sc.u_max[0]), 0.0, 0.0)

    def _solve(self, solver: Solver, guess: np.ndarray,
               p: np.ndarray) -> tuple[tuple[np.ndarray, float] | None, bool, np.ndarray | None]:
        """One solve: ((solution, objective) or None on failure, whether it stopped at its
        iteration cap and was used, its last iterate where it did not converge)."""
        w, f, converged = solver(guess, p)
        if not (np.all(np.isfinite(w)) and math.isfinite(f)):
            return None, False, None
        if converged:
            return (w, f), False, None
        if not (self.settings.accept_clear and self._first_step_clear(w, p)):
            return None, False, w
        return (w, f), True, w

    def _first_step_clear(self, w: np.ndarray, p: np.ndarray) -> bool:
        """Whether an unconverged iterate's first step can be used: x_1 = F(x_0, u_0) (gap
        ≤ 1e-6 m), every stage-0 row clear with its margin, no slack."""
        rows = self._first_rows(w, p[:self._n_p]).full().ravel()
        slack = self.layout.slacks(w)[0]
        return bool(np.all(np.abs(rows[:3]) <= 1e-6) and np.all(rows[3:] >= -1e-6) and np.all(slack <= 1e-6)
                    and abs(w[0:3] - p[:3]).max() <= 1e-6)

    def _accept(self, w: np.ndarray) -> None:
        self._guess = w
        self._age = 0
        self.plan = Plan(*self.layout.stages(w))


def _continuous(table: np.ndarray) -> np.ndarray:
    """A copy of the states ``table`` (n, 3) with its headings unwrapped: continuous along any window."""
    table = table.copy()
    table[:, 2] = np.unwrap(table[:, 2])
    return table
