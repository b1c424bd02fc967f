"""Receding-horizon certainty-equivalent control (CEC, SPEC §2) with CasADi.

The noise-free T-step problem is a multiple-shooting NLP built once (SX, exact Hessian)
and solved every step with fatrop or ipopt, warm-started from the previous solution
shifted one step. A failed solve is retried with the other solver, then replaced by the
previous plan shifted one step, then by a safe control (stop and turn to the reference).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from ..dynamics import wrap
from ..errors import ConfigError
from ..metrics import heading_cost, obstacle_arrays
from ..scenario import Scenario, Weights

SOLVERS = ("fatrop", "ipopt")
OBSTACLE_FORMS = ("distance", "squared")


def tuned_weights(weights: Weights) -> Weights:
    """The controller's default weights: the scenario's with Q ×8, q ×¼ and R ×⅒ (tuned on
    the default scenario, 20 seeds, for tighter tracking under noise; γ and h are kept)."""
    return dataclasses.replace(weights, Q=tuple(8.0 * v for v in weights.Q), q=0.25 * weights.q,
                               R=tuple(v / 10.0 for v in weights.R))


class Plan(NamedTuple):
    """A predicted plan: states (T+1, 3) x_0..x_T and controls (T, 2) u_0..u_{T-1}."""

    states: np.ndarray
    controls: np.ndarray


def _int_option(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ConfigError(name, f"must be a positive integer, got {value!r}")
    return int(value)


def _float_option(name: str, value: Any, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < 0 or (positive and value == 0):
        raise ConfigError(name, f"must be a {'positive' if positive else 'non-negative'} finite number, got {value!r}")
    return float(value)


def _bool_option(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(name, f"must be true or false, got {value!r}")
    return value


class CEC:
    """CEC tracker: ``ctrl(t, state) -> (v, ω)``.

    Problem at step t, with x_0 the measured state, r_k = r_{t+k} (headings unwrapped
    around θ_0) and e_k = x_k − r_k::

        min  Σ_{k<T} γ^k (ℓ(e_k, u_k) + ρ (s_k + s_k²)) + γ^T·w_T·(p̃_Tᵀ Q p̃_T + q h(θ̃_T))
        s.t. x_{k+1} = F(x_k, u_k) (noise-free Euler step), u_k ∈ U, s_k ≥ 0,
             ‖p_{k+1} − c_i‖ ≥ r_i + margin − s_k  for every obstacle disc i,
             ‖p_{k+1} + L·(cos θ_{k+1}, sin θ_{k+1}) − c_i‖ ≥ r_i + margin − s_k (a "nose"
             L = ``lookahead`` m ahead: the robot may not wait at the margin facing a disc,
             where it cannot back away from noise; 0 drops it),
             p_{k+1} inside the workspace shrunk by margin, up to s_k,

    ℓ being the SPEC §1 stage cost with ``weights`` (h per ``weights.heading_cost``).
    Terminal cost: the state part of ℓ scaled by ``terminal_weight`` = w_T, a cheap
    stand-in for the discounted tail Σ_{k≥T} γ^k ℓ (w_T ≈ 1/(1 − γ) would price it as
    an error held forever). Constraints on x_{k+1} are written through F(x_k, u_k), so
    every constraint and cost term lives in one stage (fatrop's structure).
    ``obstacle_form="squared"`` writes the disc rows as ‖·‖² ≥ (r_i + margin)² − s_k instead
    (the form before; the true distance measured ≈ 0.02 lower aligned error_trans). The slack
    s_k (m, m² in the squared form; part of stage k's control) keeps the NLP feasible after noise pushes the
    robot into the margin; its exact L1 penalty ρ = ``slack_weight`` keeps it zero
    whenever the hard problem is feasible. ``soft=False`` drops the slack (hard
    constraints). Variables are stage-ordered (x_0, u_0, s_0, x_1, …, x_T). With ``restart``,
    a solution that uses slack is re-solved once from a neutral guess (x_k = x_0, v
    mid-range) and replaced when that is slack-free and cheaper: warm starts can land in a
    penalised local minimum that cuts past a disc (two collisions in 20 seeds without it at
    Q ×6 and a 0.05 m nose; with the defaults, off, the benchmark seeds are collision-free
    at T = 5, 10, 20 for both solvers and held-out seeds no worse).

    Options: ``horizon`` T (steps), ``solver`` "fatrop" or "ipopt" (MUMPS),
    ``weights`` (the controller's cost weights; default :func:`tuned_weights` of the
    scenario's; reported costs always use the scenario's), ``margin`` (m),
    ``lookahead`` (m), ``lag`` (steps: the plan tracks r(t + k − lag), the reference
    delayed by a fraction of a step, a deliberate trade between state-vs-same-time and
    state-vs-previous-reference error; the default 0.03 cost 0.1 aligned and gained 1.8
    official error_trans at T = 10), ``max_iter`` (primary solver's iteration cap), ``retry`` (retry a failed solve
    with the other solver, capped at ``retry_max_iter``), ``terminal_weight``,
    ``slack_weight`` (1e4: at 1e3 a T = 20 plan preferred cutting into the margin to
    lagging behind the reference, and collided), ``soft``, ``rebuild_every_step`` (rebuild the NLP every step,
    as the seed did; for benchmarks).

    After each call, ``status`` is one of ``statuses``; ``plan`` is the last
    successfully solved :class:`Plan` (None before the first); ``n_builds`` counts NLP
    constructions; ``build_time_s`` is the first construction's time (s).
    """

    name = "cec"
    statuses = ("ok", "retried", "fallback_plan", "fallback_safe")

    def __init__(self, scenario: Scenario, horizon: int = 10, solver: str = "fatrop",
                 weights: Weights | None = None, margin: float = 0.12, max_iter: int = 50,
                 retry: bool = True, retry_max_iter: int = 300, terminal_weight: float = 5.0,
                 lookahead: float = 0.03, lag: float = 0.03, obstacle_form: str = "distance", restart: bool = False,
                 slack_weight: float = 1e4, soft: bool = True, rebuild_every_step: bool = False) -> None:
        self.scenario = scenario
        self.horizon = _int_option("horizon", horizon)
        if solver not in SOLVERS:
            raise ConfigError("solver", f"must be one of {', '.join(SOLVERS)}, got {solver!r}")
        self.solver = solver
        if weights is not None and not isinstance(weights, Weights):
            raise ConfigError("weights", f"must be a trajtrack.Weights, got {type(weights).__name__}")
        self.weights = weights or tuned_weights(scenario.weights)
        self.margin = _float_option("margin", margin)
        self.max_iter = _int_option("max_iter", max_iter)
        self.retry = _bool_option("retry", retry)
        self.retry_max_iter = _int_option("retry_max_iter", retry_max_iter)
        self.terminal_weight = _float_option("terminal_weight", terminal_weight)
        self.lookahead = _float_option("lookahead", lookahead)
        self.lag = _float_option("lag", lag)
        if obstacle_form not in OBSTACLE_FORMS:
            raise ConfigError("obstacle_form", f"must be one of {', '.join(OBSTACLE_FORMS)}, got {obstacle_form!r}")
        self.obstacle_form = obstacle_form
        self.restart = _bool_option("restart", restart)
        self.slack_weight = _float_option("slack_weight", slack_weight, positive=True)
        self.soft = _bool_option("soft", soft)
        self.rebuild_every_step = _bool_option("rebuild_every_step", rebuild_every_step)

        T = self.horizon
        self._nu = 3 if self.soft else 2           # (v, ω[, s]) per stage
        self._ns = 3 + self._nu                    # variables per stage
        self._n = T * self._ns + 3                 # all variables
        P = scenario.period_steps
        reps = -(-(P + T + 1) // P)
        base = scenario.reference_table if self.lag == 0 else \
            scenario.reference.states((np.arange(P) - self.lag) * scenario.dt)
        table = np.tile(base, (reps, 1))[:P + T + 1].copy()
        table[:, 2] = np.unwrap(table[:, 2])       # continuous headings along any window
        self._table = table
        self.n_builds = 0
        t0 = time.perf_counter()
        self._build()
        self.build_time_s = time.perf_counter() - t0
        self.reset()

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        """Build the NLP and its solvers (the primary and, with ``retry``, the other)."""
        sc, w, T = self.scenario, self.weights, self.horizon
        dt = sc.dt
        X = [ca.SX.sym(f"x{k}", 3) for k in range(T + 1)]
        U = [ca.SX.sym(f"u{k}", self._nu) for k in range(T)]
        x_init = ca.SX.sym("x_init", 3)
        R = ca.SX.sym("r", 3, T + 1)               # reference window, column k = r_{t+k}
        centers, radii = obstacle_arrays(sc)
        x_lo, x_hi, y_lo, y_hi = sc.workspace
        m = self.margin

        def state_cost(x: ca.SX, r: ca.SX) -> ca.SX:
            return (w.Q[0] * (x[0] - r[0]) ** 2 + w.Q[1] * (x[1] - r[1]) ** 2
                    + w.q * heading_cost(x[2] - r[2], w.heading_cost, cos=ca.cos))

        def clearance(q: ca.SX, c: np.ndarray, r: float) -> ca.SX:
            d2 = (q[0] - c[0]) ** 2 + (q[1] - c[1]) ** 2
            return ca.sqrt(d2) - (r + m) if self.obstacle_form == "distance" else d2 - (r + m) ** 2

        J = 0
        g, lbg, ubg, eq = [], [], [], []
        variables = []
        for k in range(T):
            x, u = X[k], U[k]
            variables += [x, u]
            if k == 0:
                g.append(x - x_init)
                lbg += [0.0] * 3
                ubg += [0.0] * 3
                eq += [True] * 3
            nxt = x + dt * ca.vertcat(u[0] * ca.cos(x[2]), u[0] * ca.sin(x[2]), u[1])
            s = u[2] if self.soft else 0
            nose = nxt[:2] + self.lookahead * ca.vertcat(ca.cos(nxt[2]), ca.sin(nxt[2]))
            path = [clearance(q, c, r) + s
                    for c, r in zip(centers, radii) for q in ((nxt, nose) if self.lookahead else (nxt,))]
            path += [nxt[0] - (x_lo + m) + s, (x_hi - m) - nxt[0] + s,
                     nxt[1] - (y_lo + m) + s, (y_hi - m) - nxt[1] + s]
            g.append(X[k + 1] - nxt)               # fatrop: the gap first, then the path rows
            lbg += [0.0] * 3
            ubg += [0.0] * 3
            eq += [True] * 3
            g += path
            lbg += [0.0] * len(path)
            ubg += [math.inf] * len(path)
            eq += [False] * len(path)
            J += w.gamma ** k * (state_cost(x, R[:, k]) + w.R[0] * u[0] ** 2 + w.R[1] * u[1] ** 2
                                 + self.slack_weight * (s + s * s))
        variables.append(X[T])
        J += w.gamma ** T * self.terminal_weight * state_cost(X[T], R[:, T])
        nlp = {"x": ca.vertcat(*variables), "p": ca.vertcat(x_init, ca.vec(R)), "f": J, "g": ca.vertcat(*g)}

        lbx = np.full(self._n, -np.inf)
        ubx = np.full(self._n, np.inf)
        for k in range(T):
            i = k * self._ns + 3
            lbx[i:i + 2] = sc.u_min
            ubx[i:i + 2] = sc.u_max
            if self.soft:
                lbx[i + 2] = 0.0
        # nlpsol inputs lbx, ubx, lbg, ubg (fixed) and empty multiplier guesses lam_x0, lam_g0
        self._bounds = [ca.DM(b) for b in (lbx, ubx, lbg, ubg)] + [ca.DM(), ca.DM()]
        names = [self.solver] + ([s for s in SOLVERS if s != self.solver] if self.retry else [])
        caps = [self.max_iter, self.retry_max_iter]
        self._solvers = [ca.nlpsol(f"cec_{n}", n, nlp, self._solver_options(n, cap, eq))
                         for n, cap in zip(names, caps)]
        self.n_builds += 1

    def _solver_options(self, solver: str, max_iter: int, equality: list[bool]) -> dict[str, Any]:
        common = {"expand": True, "print_time": False, "error_on_fail": False}
        # fatrop tol 1e-4: at 1e-6 about 1.5 % of the steps (the obstacle entering the
        # horizon) crawled to the iteration cap and went to ipopt; at 1e-4 none did.
        if solver == "fatrop":
            return {**common, "structure_detection": "auto", "equality": equality,
                    "fatrop": {"print_level": 0, "max_iter": max_iter, "tol": 1e-4, "mu_init": 1e-2,
                               "bound_push": 1e-4, "bound_frac": 1e-4}}
        return {**common, "ipopt": {"print_level": 0, "sb": "yes", "max_iter": max_iter,
                                    "linear_solver": "mumps", "warm_start_init_point": "yes",
                                    "mu_init": 1e-3}}

    # ------------------------------------------------------------------ run
    def reset(self) -> None:
        """Forget the warm start and the plan."""
        self._guess: np.ndarray | None = None
        self._age = 0                              # steps since the last successful solve
        self.plan: Plan | None = None
        self.status = "ok"

    def _shifted_guess(self, state: np.ndarray) -> np.ndarray:
        """The stored solution shifted one stage, its last stage rolled forward, x_0 = state.

        Without one (cold start): every x_k = state, controls mid-range, slack 0.5 m².
        """
        ns, n, sc = self._ns, self._n, self.scenario
        if self._guess is None:
            stage = np.concatenate([state, 0.5 * (sc.u_min + sc.u_max), [0.5] * (self._nu - 2)])
            return np.tile(stage, self.horizon + 1)[:n]
        old = self._guess
        g = np.empty(n)
        g[:n - ns] = old[ns:]
        x_last, u_last = old[n - 3:], old[n - 3 - self._nu:n - 3]
        g[n - ns:n - 3] = u_last
        dt = sc.dt
        g[n - 3:] = x_last + dt * np.array([u_last[0] * math.cos(x_last[2]), u_last[0] * math.sin(x_last[2]),
                                            u_last[1]])
        theta = g[2::ns]
        theta -= 2 * math.pi * round((theta[0] - state[2]) / (2 * math.pi))
        g[:3] = state
        return g

    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        if self.rebuild_every_step:
            self._build()
        state = np.asarray(state, dtype=float)
        T, P = self.horizon, self.scenario.period_steps
        k = t % P
        ref = self._table[k:k + T + 1].copy()
        if not np.all(np.isfinite(state)):        # nothing to plan from: stand still
            self.status = "fallback_safe"
            return self._safe_control(state, ref[0])
        ref[:, 2] -= 2 * math.pi * round((ref[0, 2] - state[2]) / (2 * math.pi))
        guess = self._shifted_guess(state)
        p = ca.DM(np.concatenate([state, ref.ravel()]))
        for i, solver in enumerate(self._solvers):
            sol = self._solve(solver, guess, p)
            if sol is not None and self.restart and self._max_slack(sol[0]) > 1e-6:
                # The plan cuts into a margin. The warm start may have led it into a penalised
                # local minimum (seen: cutting past a disc at f ≈ 1000 where a clean plan had
                # f ≈ 7); solve once more from a neutral guess, keep that if clean and cheaper.
                alt = self._solve(solver, self._restart_guess(state), p)
                if alt is not None and alt[1] < sol[1] and self._max_slack(alt[0]) <= 1e-6:
                    sol = alt
            if sol is not None:
                w, _ = sol
                self._accept(w)
                self.status = "ok" if i == 0 else "retried"
                return self.plan.controls[0].copy()
        if self.plan is not None and self._age + 1 < T:
            self._age += 1
            self._guess = guess
            self.status = "fallback_plan"
            return self.plan.controls[self._age].copy()
        self.status = "fallback_safe"
        return self._safe_control(state, ref[0])

    def _max_slack(self, w: np.ndarray) -> float:
        return float(np.max(w[5:self.horizon * self._ns:self._ns])) if self.soft else 0.0

    def _restart_guess(self, state: np.ndarray) -> np.ndarray:
        """Every x_k = state, v mid-range, ω and slack 0 (v = 0 here let a T = 5 plan stall at
        the bound v = 0; slack 0.5 m² as in the cold start let it settle inside the margin)."""
        sc = self.scenario
        stage = np.concatenate([state, [0.5 * (sc.u_min[0] + sc.u_max[0]), 0.0], [0.0] * (self._nu - 2)])
        return np.tile(stage, self.horizon + 1)[:self._n]

    def _solve(self, solver: ca.Function, guess: np.ndarray, p: ca.DM) -> tuple[np.ndarray, float] | None:
        """One solve: (solution, objective), or None on failure."""
        try:
            out = solver.call([ca.DM(guess), p, *self._bounds])
        except RuntimeError:                       # e.g. an evaluation error inside the solver
            return None
        w = out[0].full().ravel()
        f = float(out[1])
        if not (solver.stats()["success"] and np.all(np.isfinite(w)) and math.isfinite(f)):
            return None
        return w, f

    def _accept(self, w: np.ndarray) -> None:
        ns, T = self._ns, self.horizon
        self._guess = w
        self._age = 0
        states = np.concatenate([w[:T * ns].reshape(T, ns)[:, :3], w[None, -3:]])
        controls = w[:T * ns].reshape(T, ns)[:, 3:5].copy()
        self.plan = Plan(states, controls)

    def _safe_control(self, state: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Stop (v = 0) and turn toward the reference point (its heading when within 5 cm)."""
        sc = self.scenario
        dx, dy = ref[0] - state[0], ref[1] - state[1]
        target = math.atan2(dy, dx) if math.hypot(dx, dy) > 0.05 else ref[2]
        turn = target - state[2]
        om = min(max(wrap(turn) / sc.dt, sc.omega_min), sc.omega_max) if math.isfinite(turn) else 0.0
        return np.array([min(max(0.0, sc.v_min), sc.v_max), om])
