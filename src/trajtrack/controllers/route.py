"""CEC's route: where the reference crosses a gap its first-stage margin closes,
a free path near it, found once before the run, that CEC tracks instead (the reported
errors stay against the reference).

A T-step local plan cannot find a detour around gaps its margins close (course2026's
figure-eight runs through 5 cm gaps between grown discs). The route over one reference
period of P steps is

1. a dynamic programme on a grid of spacing h = v_max·Δ / ``GRID_MOVES`` over the
   workspace (coarser where cells × P would exceed ``MAX_CELL_STEPS``): the cyclic cell
   path p_0 … p_{P−1}, p_0 the free cell nearest r_0, each step at most v_top·Δ / h moves
   to one of the 8 neighbours through free cells (clearance from every obstacle and side
   at least its largest margin in the plan), least Σ_t ‖p_t − r_t‖²;
2. from there, the plan's own problem over the whole period, solved once by ipopt: CEC's
   stages (cost, kinematics, control bounds and path rows: centre, step midpoint and nose
   against every obstacle, the sides) at each one's largest margin in the plan (the tube
   a plan keeps along its horizon), without slack, cyclic (x_P = x_0 up to whole turns of
   θ), its speed at most v_top, the nose's speed gate max(0, a) smoothed
   (:func:`smooth_gate`: at the kink ipopt cycles without converging). Its states, with
   their headings, are the route: a path the robot can drive (turn rate, v ≥ v_min) that
   keeps every row of the plan. Where ipopt stops short of convergence (its iteration cap;
   a restoration phase that gives up on a point that is feasible after all), its last
   iterate is the route when it misses no row by more than ``ROW_TOL`` (CEC tracks the
   route under its own margins, so a row missed by a centimetre costs no safety).
3. where step 2 finds no route (the cell path knows no headings: it may wait in a nook
   where the robot cannot turn with its nose clear, which no drivable path can follow),
   step 1 again with turn room where the route waits, and step 2 from there: over each
   stretch of more than the tube's steps whose r_t is not free, a cell without turn room
   (nearer an obstacle than its first-stage margin plus the nose: a robot standing there,
   facing it, could not turn to take back what the noise moved it, as it cannot reverse)
   costs more than any cycle's tracking, so that cell path waits in the open. The NLP
   may bring the wait closer again, drivably. Should it fail too, the route is that cell
   path.
4. the first period from where the robot starts (:func:`start_route`): the cycle
   minimises its own tracking, and may pass a metre from x_0; a robot put down there,
   left to find the cycle with a T-step plan, may turn for it either way, or cut through
   the gap the route goes round. So the first period is the plan's problem again, from x_0
   to the route's start, each row with a slack (x_0 may be within a margin).

The route's top speed v_top is below v_max (CEC's ``route_speed``, "auto": v_max − z·σ_1/Δ)
so that the tracker keeps the speed to take back a first-stage deviation z·σ_1 in one
step. Along a route CEC's tube also grows for the reaction steps (its ``cap_steps``
"auto"), for the turn back.

A Ctrl-C during that solve ends the run (:func:`trajtrack.interrupts.check`), rather than
leaving CEC on the reference.
"""

from __future__ import annotations

import warnings
from typing import Any, Callable

import casadi as ca
import numpy as np
from scipy.ndimage import minimum_filter

from .. import interrupts
from ..problem import gap_widths, workspace_clearances
from ..scenario import Scenario
from ..shapes import Side

GRID_MOVES = 20          # grid moves in one step at v_max: h = v_max·Δ/20 (0.025 m on the example scenarios)
MAX_CELL_STEPS = 2e7     # grid cells × P held by the programme (160 MB): a coarser h beyond
MAX_ITER = 500           # ipopt iterations of step 2
ROW_TOL = 0.01           # m (rad): the most step 2's last iterate may miss a row by and still be the route
GATE_WIDTH = 0.02        # the smooth nose gate's width: the route's nose at most 1 % of L longer than CEC's

Stage = Callable[[Any, Any, Any], tuple[Any, list, Any]]


def smooth_gate(a: Any) -> Any:
    """½(a + √(a² + w²)), w = ``GATE_WIDTH``: a smooth bound of max(0, a) from above, at
    most w/2 over it (at a = 0)."""
    return 0.5 * (a + ca.sqrt(a * a + GATE_WIDTH ** 2))


def closed_gaps(scenario: Scenario, margin: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The gaps ``margin`` m closes, as segments (a, b) (2,) each: between the anchors of two
    obstacles (a disc's centre; a box's point of its midline nearest the other), or from an
    obstacle's anchor to the foot on a side, whose free width (m, with the robot's radius)
    is below 2·margin. The obstacles with the closed gap between them are one barrier:
    crossing such a segment anywhere needs a way around it."""
    obstacles = scenario.obstacles
    to_shapes, to_walls = gap_widths(scenario)
    x0, x1, y0, y1 = scenario.workspace
    out = []
    for i, a in enumerate(obstacles):
        for j in range(i + 1, len(obstacles)):
            if to_shapes[i, j] < 2 * margin:
                here = a.anchor(obstacles[j].anchor(a.anchor(None)))
                out.append((here, obstacles[j].anchor(here)))
        for side, width in zip(scenario.sides, to_walls[i]):
            if width < 2 * margin:
                c = a.anchor(_beyond(side, a.anchor(None)))
                foot = c.copy()
                foot[side.axis] = side.offset            # in gap_widths' order: x0, x1, y0, y1
                out.append((c, foot))
    return out


def _beyond(side: Side, p: np.ndarray) -> np.ndarray:
    """A point far beyond ``side`` from p, (2,)."""
    q = np.array(p, dtype=float)
    q[side.axis] = side.offset - side.sign * 1e6
    return q


def crosses_closed_gap(scenario: Scenario, positions: np.ndarray, margin: float) -> bool:
    """Whether the cyclic polyline through ``positions`` (P, 2) crosses a gap ``margin``
    closes (:func:`closed_gaps`): where a local plan cannot follow it."""
    p, q = positions, np.roll(positions, -1, axis=0)

    def side(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        return np.sign((b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0]))

    return any(np.any((side(a, b, p) != side(a, b, q)) & (side(p, q, a) != side(p, q, b)))
               for a, b in closed_gaps(scenario, margin))


def plan_route(scenario: Scenario, table: np.ndarray, margins: np.ndarray, stage: Stage,
               top_speed: float, room: np.ndarray | None = None, tube_steps: int = 0) -> np.ndarray | None:
    """The route (module docstring) along the reference states ``table`` (P, 3) of one
    period, at most ``top_speed`` v_top (m/s, within [v_min, v_max]), keeping ``margins``
    (m; obstacles then the 4 sides, as CEC's tables), with
    ``stage(x, u, r)`` -> (x', rows ≥ 0, cost) the plan's stage (CasADi SX; x, r (3,),
    u (2,)): states (P, 3), headings in (−π, π]; None where no free cyclic path exists.
    Where the NLP finds no route from the cell path, it starts again from a cell path that
    waits (over stretches of more than ``tube_steps`` whose r_t is not free) as far from
    each obstacle as its ``room`` (m, per obstacle; None: no second start). Should the NLP
    neither converge nor stop close to feasible, the route is the (last) grid's path itself,
    headed along its central differences (free at the cells, not smoothed; a warning says
    so): still a way round, where the reference would lead through the closed gap."""
    def grid(*turn_room):
        return _grid_path(scenario, scenario.v_max * scenario.dt, top_speed * scenario.dt, table[:, :2],
                          np.asarray(margins, dtype=float), *turn_room)

    cells = grid()
    if cells is None:
        return None
    route = _trajectory(scenario, table, cells, stage, top_speed)
    if route is None and room is not None:
        cells = grid(room, tube_steps)
        route = _trajectory(scenario, table, cells, stage, top_speed)
    if route is None:
        warnings.warn("CEC's route: its NLP did not converge; tracking the grid's path around the closed gaps",
                      stacklevel=3)
        route = _initial_states(scenario, table, cells, top_speed)[0]
        route[:, 2] = np.angle(np.exp(1j * route[:, 2]))
    return route


def _grid_path(scenario: Scenario, full: float, reach: float, ref: np.ndarray,
               margins: np.ndarray, room: np.ndarray | None = None, tube_steps: int = 0) -> np.ndarray | None:
    """Step 1: the cyclic cell path (P, 2) in m, each step within ``reach`` (m) on a grid
    of ``full`` / GRID_MOVES (``full`` = v_max·Δ), or None if no free cycle through p_0 exists.
    With ``room``, at the steps of a stretch of more than ``tube_steps`` whose r_t is not free
    (within an obstacle's or side's ``margins``), a cell nearer an obstacle than its ``room``
    costs more than any cycle's tracking: the fewest such steps first, then the least
    tracking cost."""
    box = tuple(scenario.workspace)
    x0, x1, y0, y1 = box
    P = len(ref)
    h = max(full / GRID_MOVES, np.sqrt((x1 - x0) * (y1 - y0) * P / MAX_CELL_STEPS))
    moves = max(1, int(round(reach / h)))
    xs, ys = np.arange(x0, x1 + 0.5 * h, h), np.arange(y0, y1 + 0.5 * h, h)
    X, Y = np.meshgrid(xs, ys, indexing="ij")

    def clearances(p: np.ndarray) -> list[np.ndarray]:
        """Each obstacle's, then each side's clearance (m) of the points p (..., 2)."""
        return ([o.distance(p, scenario.robot_radius) for o in scenario.obstacles]
                + workspace_clearances(p[..., 0], p[..., 1], box))

    def within(clear: list[np.ndarray]) -> np.ndarray:
        """Where some clearance is below its margin."""
        return np.logical_or.reduce([c < m for c, m in zip(clear, margins)])

    clear = clearances(np.stack([X, Y], axis=-1))
    blocked = within(clear)
    if blocked.all():
        return None

    def spread(J: np.ndarray, walls: np.ndarray) -> np.ndarray:
        """Least J within one step (``moves`` neighbour moves, never onto a ``walls`` cell)."""
        for _ in range(moves):
            J = minimum_filter(J, size=3, mode="constant", cval=np.inf)
            J[walls] = np.inf
        return J

    cost = [(X - ref[t, 0]) ** 2 + (Y - ref[t, 1]) ** 2 for t in range(P)]
    if room is not None:
        n = len(scenario.obstacles)
        cramped = np.logical_or.reduce([c < r for c, r in zip(clear[:n], room)])
        waits = _long_runs(within(clearances(ref)), tube_steps)
        price = P * ((x1 - x0) ** 2 + (y1 - y0) ** 2)      # above any cycle's Σ_t ‖p_t − r_t‖²
        cost = [c + price * cramped if wait else c for c, wait in zip(cost, waits)]
    start = np.unravel_index(np.argmin(np.where(blocked, np.inf, cost[0])), X.shape)
    to_go = [np.empty(0)] * (P + 1)                 # to_go[t]: least cost of t … P−1 ending at p_0
    to_go[P] = np.full(X.shape, np.inf)
    to_go[P][start] = 0.0
    for t in range(P - 1, -1, -1):
        to_go[t] = np.where(blocked, np.inf, cost[t] + spread(to_go[t + 1], blocked))
    if not np.isfinite(to_go[0][start]):
        return None
    path, w = [start], moves + 1
    for t in range(1, P):                           # forward, each step within a window of its reach
        i, j = path[-1]
        box_i, box_j = slice(max(i - w, 0), i + w + 1), slice(max(j - w, 0), j + w + 1)
        here = np.full(blocked[box_i, box_j].shape, np.inf)
        here[i - box_i.start, j - box_j.start] = 0.0
        near = np.where(np.isfinite(spread(here, blocked[box_i, box_j])), to_go[t][box_i, box_j], np.inf)
        a, b = np.unravel_index(np.argmin(near), near.shape)
        path.append((a + box_i.start, b + box_j.start))
    i, j = np.array(path).T
    return np.column_stack([xs[i], ys[j]])


def _long_runs(flags: np.ndarray, longest: int) -> np.ndarray:
    """``flags`` (P,) bool, cyclic, kept only in runs of more than ``longest`` True in a row."""
    P, out = len(flags), np.zeros(len(flags), dtype=bool)
    if flags.all():
        return flags & (P > longest)
    first = int(np.argmin(flags))                   # a False: the runs start after it
    order = (np.arange(P) + first) % P
    run: list[int] = []
    for i in [*order, order[0]]:
        if flags[i]:
            run.append(i)
        else:
            if len(run) > longest:
                out[run] = True
            run = []
    return out


def _initial_states(scenario: Scenario, table: np.ndarray, cells: np.ndarray,
                    top_speed: float) -> tuple[np.ndarray, np.ndarray, int]:
    """A guess for step 2 from the cell path (P, 2): states (P, 3) heading along the cells'
    central differences (r's heading where they stand), controls (P, 2) within U (v at
    most ``top_speed``), and the
    turns k the headings make over the cycle (θ_P = θ_0 + 2πk)."""
    ahead = np.roll(cells, -1, axis=0) - np.roll(cells, 1, axis=0)
    theta = np.where(np.hypot(*ahead.T) > 0, np.arctan2(ahead[:, 1], ahead[:, 0]), table[:, 2])
    turns = np.angle(np.exp(1j * (np.roll(theta, -1) - theta)))
    theta = theta[0] + np.concatenate([[0.0], np.cumsum(turns[:-1])])
    controls = _controls(scenario, np.linalg.norm(np.roll(cells, -1, axis=0) - cells, axis=1), turns, top_speed)
    return np.column_stack([cells, theta]), controls, int(round(turns.sum() / (2 * np.pi)))


def _controls(scenario: Scenario, steps: np.ndarray, turns: np.ndarray, top_speed: float) -> np.ndarray:
    """Controls (n, 2) within U, v at most ``top_speed``, nearest to moving ``steps`` (n,) m
    and turning ``turns`` (n,) rad in one step Δ: a guess for a route's NLP."""
    return np.column_stack([np.clip(steps / scenario.dt, scenario.v_min, top_speed),
                            np.clip(turns / scenario.dt, scenario.omega_min, scenario.omega_max)])


def _trajectory(scenario: Scenario, table: np.ndarray, cells: np.ndarray, stage: Stage,
                top_speed: float) -> np.ndarray | None:
    """Step 2: the plan's NLP over the whole period, cyclic, v ≤ ``top_speed``, from the
    cell path (P, 2): states (P, 3), or None if ipopt's last iterate misses a row by more
    than ``ROW_TOL``."""
    P = len(table)
    x0, u0, turns = _initial_states(scenario, table, cells, top_speed)
    X, U = ca.SX.sym("x", 3, P), ca.SX.sym("u", 2, P)
    whole_turns = ca.DM([0.0, 0.0, 2 * np.pi * turns])
    J, rows, kinds = 0, [], []
    for t in range(P):
        nxt, path, cost = stage(X[:, t], U[:, t], ca.DM(table[t]))
        J += cost
        rows += [nxt - (X[:, t + 1] if t + 1 < P else X[:, 0] + whole_turns), *path]
        kinds += [True] * 3 + [False] * len(path)
    states = _solve(scenario, X, U, (), J, rows, kinds, np.concatenate([x0.ravel(), u0.ravel()]), top_speed)
    if states is None:
        return None
    states[:, 2] = np.angle(np.exp(1j * states[:, 2]))
    return states


def start_route(scenario: Scenario, table: np.ndarray, route: np.ndarray, stage: Stage, top_speed: float,
                penalty: float) -> np.ndarray | None:
    """Step 4: the first period from the start x_0 to the route, states (P, 3) X_0 = x_0 …
    X_{P−1}, X_P = ``route`` [0] (up to whole turns): the plan's stages along ``table``
    (P, 3), v ≤ ``top_speed``, each path row given a slack of L1 weight ``penalty`` (x_0
    may lie within a margin, or face an obstacle it must turn from); None where ipopt does
    not converge. Headings continuous from θ_0."""
    P = len(table)
    start = np.asarray(scenario.x0, dtype=float)
    guess = np.vstack([start, route[1:], route[:1]])        # x_0, then the route, back to its start
    guess[:, 2] = np.unwrap(guess[:, 2])
    step = np.diff(guess, axis=0)
    controls = _controls(scenario, np.hypot(step[:, 0], step[:, 1]), step[:, 2], top_speed)
    X, U = ca.SX.sym("x", 3, P - 1), ca.SX.sym("u", 2, P)
    states = [ca.DM(start), *(X[:, t] for t in range(P - 1)), ca.DM(guess[-1])]
    J, rows, kinds, slacks = 0, [], [], []
    for t in range(P):
        nxt, path, cost = stage(states[t], U[:, t], ca.DM(table[t]))
        S = ca.SX.sym(f"s{t}", len(path))
        J += cost + penalty * ca.sum1(S)
        rows += [nxt - states[t + 1], *(row + S[i] for i, row in enumerate(path))]
        kinds += [True] * 3 + [False] * len(path)
        slacks.append(S)
    S = ca.vertcat(*slacks)
    w0 = np.concatenate([guess[1:-1].ravel(), controls.ravel(), np.zeros(S.numel())])
    path = _solve(scenario, X, U, (S,), J, rows, kinds, w0, top_speed, iterate=False)
    return None if path is None else np.vstack([start, path])


def _solve(scenario: Scenario, X: ca.SX, U: ca.SX, extra: tuple[ca.SX, ...], J: ca.SX, rows: list,
           kinds: list[bool], guess: np.ndarray, top_speed: float, iterate: bool = True) -> np.ndarray | None:
    """ipopt on states X (3, n), controls U (2, m) within U (v ≤ ``top_speed``) and ``extra``
    variables ≥ 0: objective J, ``rows`` (equalities where ``kinds``, else ≥ 0), from
    ``guess``: the states (n, 3), or None where ipopt does not converge and (with
    ``iterate``) its last iterate misses a row by more than ``ROW_TOL``."""
    n, m = X.shape[1], U.shape[1]
    w = ca.vertcat(ca.vec(X), ca.vec(U), *extra)
    g = ca.vertcat(*rows)
    eq = np.array(kinds)
    low = np.zeros(len(eq))
    high = np.where(eq, 0.0, np.inf)
    n_extra = sum(e.numel() for e in extra)
    lbx = np.concatenate([np.full(3 * n, -np.inf), np.tile(scenario.u_min, m), np.zeros(n_extra)])
    ubx = np.concatenate([np.full(3 * n, np.inf), np.tile([top_speed, scenario.omega_max], m),
                          np.full(n_extra, np.inf)])
    solver = ca.nlpsol("route", "ipopt", {"x": w, "f": J, "g": g},
                       {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "max_iter": MAX_ITER}})
    out = solver(x0=guess, lbg=low, ubg=high, lbx=lbx, ubx=ubx)
    interrupts.check()                              # ipopt stops at a Ctrl-C, and may keep it
    if not solver.stats()["success"]:
        if not iterate:
            return None
        rows_at = np.asarray(ca.Function("rows", [w], [g])(out["x"]), dtype=float).ravel()
        if not np.max(np.maximum(low - rows_at, rows_at - high), initial=0.0) <= ROW_TOL:
            return None
    return np.asarray(out["x"], dtype=float)[:3 * n].reshape(n, 3)
