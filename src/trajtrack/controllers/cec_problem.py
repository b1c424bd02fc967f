"""CEC's NLP built once: the stages (:func:`~trajtrack.controllers.cec_nlp.stage_rows`)
over the variable layout (:class:`~trajtrack.controllers.cec_layout.Layout`), the terminal
cost passed in, the bounds, and the solvers (the primary and, with ``retry``, the other),
on compiled code where the design says so."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca
import numpy as np

from ..problem import control_cost, state_cost
from ..scenario import Scenario, Weights
from .cec_design import CECDesign
from .cec_layout import Layout
from .cec_nlp import Solver, rebound, slack_prices, solver_options, stage_rows
from .cec_settings import SOLVERS, CECSettings
from .compiled import build_context, compiled_solvers
from .terminal import QuadraticTerminal, TerminalCost


@dataclass(frozen=True, eq=False)
class Problem:
    """A built NLP: ``solvers`` (the primary, the retry's, then the cold solver: the
    primary's at ``cold_max_iter``, where that exceeds ``max_iter``), ``n_warm`` how many of
    them (from the first) solve from a warm guess, ``bounds`` [lbx, ubx, lbg, ubg] shared by them (the guard
    bounds v_0 in place), ``first_rows(w, p)`` (stage 0's gap and path rows),
    ``objective(w, p)``, ``n_p`` the stages' parameters and ``compiled`` whether the primary
    solver runs compiled code."""

    solvers: list[Solver]
    n_warm: int
    bounds: list[np.ndarray]
    first_rows: ca.Function
    objective: ca.Function
    n_p: int
    compiled: bool


WEIGHTS = 6   # the cost weights among the parameters: Q (2), q, R (2), w_T


class SymbolicWeights(NamedTuple):
    """The cost weights as NLP parameters, read as :class:`~trajtrack.scenario.Weights` are
    by :func:`~trajtrack.problem.state_cost` and :func:`~trajtrack.problem.control_cost`."""

    Q: tuple[ca.SX, ca.SX]
    q: ca.SX
    R: tuple[ca.SX, ca.SX]
    heading_cost: str


def weight_values(weights: Weights, terminal_weight: float) -> np.ndarray:
    """The cost-weight parameters: (Q_x, Q_y, q, R_v, R_ω, w_T)."""
    return np.array([*weights.Q, weights.q, *weights.R, terminal_weight], dtype=float)


_BUILT: dict[str, Problem] = {}   # NLPs built in this process, by what determines them (not the weights)
MOST_BUILT = 16


def build(s: CECSettings, sc: Scenario, d: CECDesign, weights: Weights, layout: Layout,
          terminal: TerminalCost) -> Problem:
    """:func:`build_problem`, once a process for what determines the NLP: a CEC whose
    settings differ from one built before only in their cost weights gets that one's
    solvers, with bounds of its own (not with ``rebuild_every_step``, nor with a terminal
    cost other than :class:`QuadraticTerminal`, which may hold state of its own)."""
    if s.rebuild_every_step or type(terminal) is not QuadraticTerminal:
        return build_problem(s, sc, d, weights, layout, terminal)
    own = {k: v for k, v in s.to_dict().items() if k not in ("weights", "terminal_weight")}
    key = json.dumps([own, sc.to_dict(), d.nose_length, d.nose_speed, d.risk_spreads.tolist(), d.compiled,
                      weights.gamma, weights.heading_cost, build_context()], sort_keys=True, default=repr)
    if key not in _BUILT:
        if len(_BUILT) >= MOST_BUILT:
            _BUILT.pop(next(iter(_BUILT)))
        _BUILT[key] = build_problem(s, sc, d, weights, layout, terminal)
    built = _BUILT[key]
    solvers, bounds = rebound(built.solvers, built.bounds)
    return dataclasses.replace(built, solvers=solvers, bounds=bounds)


def build_problem(s: CECSettings, sc: Scenario, d: CECDesign, weights: Weights, layout: Layout,
                  terminal: TerminalCost) -> Problem:
    """The NLP of a CEC with settings ``s`` and design ``d`` on ``sc``, discounted by
    ``weights.gamma`` (its heading cost's form too); parameters x_0, the reference window
    (3, T+1), the margins (obstacles + 4 sides, T), the midpoint margins (obstacles, T) and
    the cost weights (:func:`weight_values`: so one build, and one compiled library, serves
    every weight), then the terminal cost's."""
    T = s.horizon
    X = [ca.SX.sym(f"x{k}", 3) for k in range(T + 1)]
    U = [ca.SX.sym(f"u{k}", layout.nu) for k in range(T)]
    x_init = ca.SX.sym("x_init", 3)
    ref = ca.SX.sym("r", 3, T + 1)             # reference window, column k = r_{t+k}
    n = len(sc.obstacles)
    M = ca.SX.sym("margin", n + 4, T)          # margins (m): obstacles then sides × stages
    MM = ca.SX.sym("mid_margin", n, T)         # midpoint margins (m)
    wp = ca.SX.sym("weights", WEIGHTS)
    cost = SymbolicWeights((wp[0], wp[1]), wp[2], (wp[3], wp[4]), weights.heading_cost)
    J, rows, lbg, ubg, eq, variables = 0, [X[0] - x_init], [0.0] * 3, [0.0] * 3, [True] * 3, []
    price = ca.DM(slack_prices(sc, layout.slack_points))
    for k in range(T):
        x, u = X[k], U[k]
        variables += [x, u]
        nxt, path, risk = stage_rows(s, sc, k, x, u, margins=M, mid_margins=MM, nose=d.nose_length,
                                     nose_speed=d.nose_speed, spread=float(d.risk_spreads[k]))
        rows += [X[k + 1] - nxt, *path]        # fatrop: the gap first, then the path rows
        if k == 0:
            first = ca.vertcat(*rows[1:])      # stage 0's gap and path rows
        lbg += [0.0] * (3 + len(path))
        ubg += [0.0] * 3 + [math.inf] * len(path)
        eq += [True] * 3 + [False] * len(path)
        slack = u[2:]
        J += weights.gamma ** k * (state_cost(x - ref[:, k], cost, ca.cos) + control_cost(u, cost) + risk
                                   + s.slack_weight * ca.dot(price, slack + s.slack_quad * slack * slack))
    variables.append(X[T])
    w, p = ca.vertcat(*variables), ca.vertcat(x_init, ca.vec(ref), ca.vec(M), ca.vec(MM), wp)
    e_T = X[T] - ref[:, T]
    quadratic = weights.gamma ** T * (wp[5] * state_cost(e_T, cost, ca.cos))
    terminal.prepare(d.compiled)
    nlp = terminal.problem(w, p, J, ca.vertcat(*rows), e_T, quadratic, weights.gamma ** T)
    bounds = [*variable_bounds(sc, layout), np.array(lbg, dtype=float), np.array(ubg, dtype=float)]
    solvers, n_warm, compiled = _solvers(s, d, nlp, eq, bounds)
    return Problem(solvers, n_warm, bounds, ca.Function("first_rows", [w, p], [first]),
                   ca.Function("objective", [nlp["x"], nlp["p"]], [nlp["f"]]), p.numel(), compiled)


def _solvers(s: CECSettings, d: CECDesign, nlp: dict, eq: list[bool],
             bounds: list[np.ndarray]) -> tuple[list[Solver], int, bool]:
    """The solvers of ``nlp`` (``s.solver``, then the other with ``retry``, then ``s.solver``
    at ``cold_max_iter`` where that exceeds ``max_iter``), compiled when the design says so
    and the problem is SX; how many are warm; whether the primary runs compiled code."""
    names = [s.solver] + ([n for n in SOLVERS if n != s.solver] if s.retry else [])
    caps = [s.max_iter, s.retry_max_iter][:len(names)]
    n_warm = len(names)
    if s.cold_max_iter > s.max_iter:
        names, caps = [*names, s.solver], [*caps, s.cold_max_iter]
    expand = isinstance(nlp["x"], ca.SX)
    options = [solver_options(n, cap, eq, expand) for n, cap in zip(names, caps)]
    functions = [ca.nlpsol(f"cec_{n}", n, nlp, opts) for n, opts in zip(names, options)]
    compiled = False
    if expand and d.compiled:
        built = compiled_solvers(functions, names, options, strict=s.compiled is True)
        compiled = built[0] is not functions[0]
        functions = built
    return [Solver(f, bounds) for f in functions], n_warm, compiled


def variable_bounds(sc: Scenario, layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """lbx, ubx of the variables: u ∈ U, s ≥ 0, states free."""
    lbx, ubx = np.full(layout.size, -np.inf), np.full(layout.size, np.inf)
    for k in range(layout.horizon):
        i = layout.control(k)
        lbx[i], ubx[i] = sc.u_min, sc.u_max
        lbx[i.stop:layout.inputs(k).stop] = 0.0
    return lbx, ubx
