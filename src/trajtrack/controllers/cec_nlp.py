"""CEC's NLP, stage by stage: the successor, the path rows (:class:`Clearance` objects: the
centre, nose and midpoint of each step against every obstacle, and the workspace's
sides, each with its margin parameter), the optional risk cost, and the solvers'
options (docs/problem.md §4)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import casadi as ca
import numpy as np

from ..dynamics import casadi_step, wrap
from ..scenario import Scenario
from ..shapes import Shape
from .risk import reaction_steps
from .settings import Settings


@dataclass(frozen=True)
class Points:
    """The points of stage k a path row reads, each indexed [0], [1] for x, y: the successor's
    ``centre``, its ``nose`` and the step's ``mid``-point; the margin parameters ``margins``
    (obstacles then sides, × T) and ``mid_margins`` (obstacles × T)."""

    k: int
    centre: Any
    nose: Any
    mid: Any
    margins: Any
    mid_margins: Any


@dataclass(frozen=True)
class Clearance:
    """A path row: ``shape``'s clearance (grown by ``grow`` m, the robot's radius) at one
    ``point`` of a stage ("centre", "nose" or "mid") less its margin, row ``row`` of the
    margin parameters: margins[row, k] at the centre, the first stage's margins[row, 0] at
    the nose (the reaction margin), mid_margins[row, k] at the midpoint. ``offset``: the
    margin is taken off the clearance at no margin (a workspace side, whose clearance is
    that difference), so the row and the risk cost share that expression."""

    shape: Shape
    row: int
    point: str
    grow: float
    offset: bool = False

    def free(self, at: Points) -> Any:
        """The clearance at no margin (the exact form: the risk cost's)."""
        p = getattr(at, self.point)
        return self.shape.clearance(p[0], p[1], self.grow, 0.0, ca.sqrt)

    def expression(self, at: Points, squared: bool, free: Any = None) -> Any:
        """The row at stage ``at`` (≥ 0 when clear; ``squared``: the squared-distance form);
        ``free``: :meth:`free`, where it is built already."""
        if self.point == "mid":
            margin = at.mid_margins[self.row, at.k]
        else:
            margin = at.margins[self.row, 0 if self.point == "nose" else at.k]
        if self.offset:
            return (self.free(at) if free is None else free) - margin
        p = getattr(at, self.point)
        return self.shape.clearance(p[0], p[1], self.grow, margin, ca.sqrt, squared)


def row_points(nose: bool, midpoint: bool) -> tuple[str, ...]:
    """The points a stage's path rows read: the centre, then the nose and the midpoint (with
    ``nose``, ``midpoint``); each has a slack of its own."""
    return ("centre",) + ("nose",) * nose + ("mid",) * midpoint


def slack_prices(sc: Scenario, points: tuple[str, ...]) -> list[float]:
    """Each point's slack price, relative to ρ: 1, but 1/n for the nose, n the reaction steps
    (:func:`~trajtrack.controllers.risk.reaction_steps`): a robot facing an obstacle turns
    for n steps before it can move away, and n stages of a nose within s of its margin cost
    what one stage of the centre within s does, so where both cannot be kept, the centre's
    margin is."""
    return [1.0 / reaction_steps(sc) if point == "nose" else 1.0 for point in points]


def path_constraints(sc: Scenario, nose: bool, midpoint: bool) -> tuple[Clearance, ...]:
    """CEC's path rows on ``sc``: per obstacle its row at each of :func:`row_points`, then
    each side of the workspace at the centre."""
    rows: list[Clearance] = []
    points = row_points(nose, midpoint)
    for i, shape in enumerate(sc.obstacles):
        rows += [Clearance(shape, i, point, sc.robot_radius) for point in points]
    n = len(sc.obstacles)
    return (*rows, *(Clearance(side, n + j, "centre", 0.0, offset=True) for j, side in enumerate(sc.sides)))


def hinge(a: Any) -> Any:
    """max(0, a): the nose's length gate in CEC's plan."""
    return ca.fmax(0.0, a)


def stage_rows(s: Settings, sc: Scenario, k: int, x: ca.SX, u: ca.SX, *, margins: Any, mid_margins: Any,
               nose: float, nose_speed: float, spread: float,
               gate: Callable[[Any], Any] = hinge) -> tuple[ca.SX, list, Any]:
    """Stage k (x (3,), u) of a CEC with settings ``s``: the successor under the scenario's
    kinematic model (``sc.model``: Euler, or exact for the exact and MuJoCo plants), its
    path rows (:func:`path_constraints`, ≥ 0 when clear; with ``s.soft``, each point's
    slack u[2 + j] added to its rows, j its place in :func:`row_points`) with the margins (m)
    ``margins`` (obstacles then sides, × T) and ``mid_margins`` (the steps' midpoints,
    obstacles × T), parameters or numbers, and its risk cost λ·Σ_i Φ(−c_i/σ_k) over the
    centre's clearances c_i, σ_k = ``spread`` (m).

    The nose point p + L(cos θ, sin θ), L = ``nose`` (m), keeps the first-stage margin
    margins[:, 0] (shortened to nothing at ``nose_speed`` m/s, 0: a fixed nose: L·gate(1 − v /
    ``nose_speed``), ``gate`` max(0, ·) or a smooth bound of it): facing an obstacle the
    centre keeps L more, tangent to it none (risk.reaction_nose)."""
    nxt = casadi_step(x, u, sc.dt, sc.model)
    length = nose * gate(1.0 - u[0] / nose_speed) if nose_speed > 0 else nose
    at = Points(k, (nxt[0], nxt[1]), nxt[:2] + length * ca.vertcat(ca.cos(nxt[2]), ca.sin(nxt[2])),
                0.5 * (x[:2] + nxt[:2]), margins, mid_margins)
    squared = s.obstacle_form == "squared"
    points = row_points(bool(nose), s.midpoint)
    rows, clear = [], []
    for c in path_constraints(sc, bool(nose), s.midpoint):
        priced = bool(s.risk_weight) and c.point == "centre"
        free = c.free(at) if priced or c.offset else None
        rows.append(c.expression(at, squared, free) + (u[2 + points.index(c.point)] if s.soft else 0))
        clear += [free] if priced else []
    risk = s.risk_weight * sum(0.5 * (1.0 + ca.erf(-q / (spread * math.sqrt(2.0)))) for q in clear) if clear else 0
    return nxt, rows, risk


def solver_options(solver: str, max_iter: int, equality: list[bool], expand: bool = True) -> dict[str, Any]:
    """nlpsol options of ``solver`` (fatrop tol 1e-4: at 1e-6 some solves crawled to the
    iteration cap when an obstacle entered the horizon); ``expand`` the problem to SX (not
    possible for an MX problem holding a B-spline); ``error_on_fail``: an unconverged solve
    raises, after writing its last iterate (how :class:`Solver` tells convergence)."""
    common = {"expand": expand, "print_time": False, "error_on_fail": True}
    if solver == "fatrop":
        return {**common, "structure_detection": "auto", "equality": equality,
                "fatrop": {"print_level": 0, "max_iter": max_iter, "tol": 1e-4, "mu_init": 1e-2,
                           "bound_push": 1e-4, "bound_frac": 1e-4}}
    return {**common, "ipopt": {"print_level": 0, "sb": "yes", "max_iter": max_iter,
                                "linear_solver": "mumps", "warm_start_init_point": "yes", "mu_init": 1e-3}}


class Solver:
    """An nlpsol (options of :func:`solver_options`) called through CasADi's zero-copy buffer:
    its inputs x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0 and outputs x, f, … are NumPy arrays
    bound once, so a call converts nothing (0.08–0.16 ms a call less than ``Function.call``
    with DMs, the same iterates: benchmarks/results/cec.md). ``bounds`` (lbx, ubx, lbg, ubg) are bound as given: change
    them in place, and solvers given the same arrays share them."""

    def __init__(self, function: ca.Function, bounds: list[np.ndarray]) -> None:
        self.function = function
        self._buffer, self._evaluate = function.buffer()
        self._x0, self._p = np.zeros(function.nnz_in(0)), np.zeros(function.nnz_in(1))
        self._inputs = [self._x0, self._p, *bounds, np.zeros(function.nnz_in(6)), np.zeros(function.nnz_in(7))]
        self._outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        for i, a in enumerate(self._inputs):
            self._buffer.set_arg(i, memoryview(a))
        for i, a in enumerate(self._outputs):
            self._buffer.set_res(i, memoryview(a))

    def __getstate__(self) -> dict[str, Any]:     # a buffer does not pickle: it is bound again
        return {"function": self.function, "bounds": self._inputs[2:6]}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["function"], state["bounds"])

    def __call__(self, x0: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float, bool]:
        """Solve from the guess x0 (n,) with parameters p: (x (n,), objective, converged).
        Unconverged, x is the last iterate (NaN where the solver wrote none)."""
        self._x0[:] = x0
        self._p[:] = p
        self._outputs[0].fill(math.nan)
        self._outputs[1].fill(math.nan)
        try:
            self._evaluate()
            converged = True
        except RuntimeError:            # error_on_fail: not converged, or an evaluation error
            converged = False
        except SystemError as error:    # the buffer returns with a signal handler's exception set
            if isinstance(error.__cause__, KeyboardInterrupt):
                raise KeyboardInterrupt from None
            raise
        return self._outputs[0].copy(), float(self._outputs[1][0]), converged


def rebound(solvers: list[Solver], bounds: list[np.ndarray]) -> tuple[list[Solver], list[np.ndarray]]:
    """Copies of ``bounds`` and solvers of the same functions bound to them, shared by those
    solvers only (a bound changed in place reaches them all, and nothing else)."""
    own = [b.copy() for b in bounds]
    return [Solver(s.function, own) for s in solvers], own


def safe_control(sc: Scenario, state: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Stop (v = 0) and turn toward the reference point (its heading when within 5 cm)."""
    dx, dy = ref[0] - state[0], ref[1] - state[1]
    target = math.atan2(dy, dx) if math.hypot(dx, dy) > 0.05 else ref[2]
    turn = target - state[2]
    om = min(max(wrap(turn) / sc.dt, sc.omega_min), sc.omega_max) if math.isfinite(turn) else 0.0
    return np.array([min(max(0.0, sc.v_min), sc.v_max), om])
