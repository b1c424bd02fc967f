"""CEC's route (issue #9): where the reference crosses a gap the first-stage margin closes,
CEC tracks a free path found before the run instead."""

from __future__ import annotations

import itertools
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, strategies as st

from trajtrack import ConfigError, Scenario, simulate
from trajtrack.bound import lower_bound
from trajtrack.controllers import CEC
from trajtrack.controllers.cec import REHEARSAL_SEED
from trajtrack.controllers.cec_design import LOST_CELL, plan_design_route, resolve, strays
from trajtrack.controllers.cec_settings import CECSettings
from trajtrack.controllers import cec_design, route as route_module
from trajtrack.controllers.route import closed_gaps, crosses_closed_gap
from trajtrack.metrics import is_unsafe
from trajtrack.problem import obstacle_arrays, segment_clearance
from trajtrack.references import Circle
from trajtrack.scenarios import random_scenario
from trajtrack.scenario import Obstacle
from trajtrack.shapes import Disc

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "scenarios"
COURSE = EXAMPLES / "course2026.toml"


@pytest.fixture(scope="module")
def course() -> Scenario:
    return Scenario.from_toml(COURSE)


@pytest.fixture(scope="module")
def course_cec(course) -> CEC:
    """CEC on course2026 with its library defaults (simulate resets it)."""
    return CEC(course)


def _routed_design(map_seed: int) -> tuple[Scenario, CECSettings, cec_design.CECDesign]:
    """Family map ``map_seed``, CEC's default settings there and their design, routed."""
    sc = random_scenario(map_seed)
    s = CECSettings.make(None, sc)
    return sc, s, resolve(sc, s, routed=True)


def _steps_within_limits(sc: Scenario, states: np.ndarray, speed: float, tol: float) -> bool:
    """Whether each step of ``states`` (n, 3) turns at most ω_max·Δ and moves at most speed·Δ."""
    turn = np.abs(np.angle(np.exp(1j * np.diff(states[:, 2]))))
    step = np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1)
    return bool(turn.max() <= sc.omega_max * sc.dt + tol and step.max() <= speed * sc.dt + tol)


def test_the_route_engages_only_where_a_closed_gap_is_crossed(course):
    margin = CEC(course, horizon=2).design.first_margin
    assert margin == pytest.approx(0.178, abs=1e-3)
    # course2026: the 5 cm gaps between (±1, 0) and (±2.35, ±0.95), and those discs to the
    # side walls (past them), are closed; the figure-eight crosses the first two
    gaps = closed_gaps(course, margin)
    assert len(gaps) == 4
    assert crosses_closed_gap(course, course.reference_table[:, :2], margin)
    assert not crosses_closed_gap(course, course.reference_table[:, :2], 0.02)   # at 2 cm they are open
    # the example scenarios' references cross no closed gap, and their CEC (not lost in its
    # rehearsal) tracks the reference
    for name in ("default", "circle", "waypoints", "cluttered", "figure8_discs"):
        sc = Scenario.from_toml(EXAMPLES / f"{name}.toml")
        assert not resolve(sc, CECSettings(horizon=2)).routed, name
        assert CEC(sc, compiled=False).route is None, name


def test_course2026_route_keeps_the_margin_and_goes_around(course):
    ctrl = CEC(course, horizon=2)
    route, margin, tube = ctrl.route, ctrl.design.first_margin, ctrl.design.margins.max(axis=1)
    P = course.period_steps
    assert route.shape == (P, 3)
    # the first period runs from x_0 onto the route; from the second on, the table is the route
    np.testing.assert_allclose(ctrl.reference_window(0)[0, :2], course.x0[:2])
    np.testing.assert_allclose(ctrl.reference_window(P)[0, :2], route[0, :2])
    p, q = route[:, :2], np.roll(route[:, :2], -1, axis=0)
    # every point and every step's midpoint keeps each disc's and wall's largest margin in
    # the plan (the NLP's rows; at T = 2, z·σ_2 = 0.252 m by the discs with a closed gap,
    # 0.189 m by the two that bound the 0.4 m corridor), steps ≤ v_top·Δ, and no closed gap
    # crossed
    centers, radii = obstacle_arrays(course)
    assert tube[:4] == pytest.approx([0.252, 0.252, 0.189, 0.189], abs=1e-3)
    for pts in (p, 0.5 * (p + q)):
        disc = np.linalg.norm(pts[:, None] - centers, axis=-1) - radii
        assert np.all(disc >= tube[:4] - 1e-6)
        assert segment_clearance(course, pts, pts).min() >= margin - 1e-6
    assert np.linalg.norm(q - p, axis=1).max() <= ctrl.design.route_speed * course.dt + 1e-6
    assert not crosses_closed_gap(course, p, margin)
    # a metre from every disc the route is the reference (a detour's ends spread over a few
    # steps, the route slower than the reference can be there); at the closed gaps it leaves it by metres
    base = course.reference.states((np.arange(P) - ctrl.settings.lag) * course.dt)
    deviation = np.linalg.norm(p - base[:, :2], axis=1)
    far = np.min(np.linalg.norm(base[:, None, :2] - centers, axis=-1) - radii, axis=1) > 1.0
    assert far.sum() >= 15 and deviation[far].max() < 0.05 and np.median(deviation[far]) < 0.002
    assert deviation.max() > 1.5
    # headings: the reference's where the route runs along it (off where a detour begins)
    turn = np.abs(np.angle(np.exp(1j * (route[far, 2] - base[far, 2]))))
    assert np.median(turn) < 0.02 and np.mean(turn < 0.1) > 0.75


def test_route_without_obstacles_is_the_reference():
    # nothing in the way: the plan's problem over the period is solved by the reference's
    # positions, up to the little its control cost trades; the Euler robot heads along each
    # chord r_t → r_{t+1}, half a step's turn behind the tangent
    sc = Scenario(reference=Circle(radius=1.5, period=20.0), obstacles=(), x0=(1.5, 0.0, np.pi / 2))
    assert sc.model == "euler"
    ctrl = CEC(sc, horizon=2, route=True)
    base = sc.reference.states((np.arange(sc.period_steps) - ctrl.settings.lag) * sc.dt)
    np.testing.assert_allclose(ctrl.route[:, :2], base[:, :2], atol=1e-3)
    chord = np.roll(base[:, :2], -1, axis=0) - base[:, :2]
    heading = np.arctan2(chord[:, 1], chord[:, 0])
    assert np.abs(np.angle(np.exp(1j * (ctrl.route[:, 2] - heading)))).max() < 0.01


def _dp_reference(free: np.ndarray, cost: np.ndarray, start: tuple[int, int], moves: int) -> float:
    """The grid programme in plain Python: reachable sets by breadth-first search over free
    cells (8 neighbours, ``moves`` moves), least cost of a cycle through ``start``."""
    n, m = free.shape
    cells = [c for c in itertools.product(range(n), range(m)) if free[c]]

    def reach(c):
        seen, frontier = {c}, {c}
        for _ in range(moves):
            frontier = {(a + da, b + db) for a, b in frontier for da in (-1, 0, 1) for db in (-1, 0, 1)
                        if 0 <= a + da < n and 0 <= b + db < m and free[a + da, b + db]} - seen
            seen |= frontier
        return seen

    R = {c: reach(c) for c in cells}
    P = len(cost)
    J = {c: (0.0 if c == start else np.inf) for c in cells}
    for t in range(P - 1, -1, -1):
        J = {c: cost[t][c] + min(J[d] for d in R[c]) for c in cells}
    return J[start]


@pytest.mark.parametrize("reach, moves", [(0.4, 2), (0.2, 1)])
@pytest.mark.parametrize("room", [None, 0.2])
def test_grid_programme_matches_a_plain_reference(monkeypatch, reach, moves, room):
    # a 1.2 m box, h = 0.2 m (v_max·Δ = 0.4 m by 2 moves; a top speed of half that, 1 move),
    # one disc in the middle; the reference a small square loop through it. With ``room``,
    # at the steps whose reference point is inside the disc's margin, a cell within 0.2 m
    # of the disc costs more than any cycle's tracking: the plain programme prices it so
    monkeypatch.setattr(route_module, "GRID_MOVES", 2)
    box, full, margin = (0.0, 1.2, 0.0, 1.2), 0.4, 0.05
    geometry = SimpleNamespace(workspace=box, obstacles=(Disc((0.6, 0.6), 0.25),), robot_radius=0.0)
    ref = np.array([[0.2, 0.6], [0.6, 0.6], [1.0, 0.6], [1.0, 1.0], [0.6, 1.0], [0.2, 1.0]])
    cells = route_module._grid_path(geometry, full, reach, ref, np.full(5, margin),
                                    None if room is None else np.array([room]))
    h = full / 2
    xs = np.arange(0.0, 1.2 + 0.5 * h, h)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    disc = np.hypot(X - 0.6, Y - 0.6) - 0.25
    clear = np.minimum.reduce([X, 1.2 - X, Y, 1.2 - Y, disc])
    free = clear >= margin
    waits = np.hypot(*(ref - 0.6).T) - 0.25 < margin           # r_t not free: only (0.6, 0.6)
    cramped = disc < (room or 0.0)
    track = np.array([(X - r[0]) ** 2 + (Y - r[1]) ** 2 for r in ref])
    cost = track + len(ref) * 2 * 1.2 ** 2 * (waits[:, None, None] & cramped)
    start = np.unravel_index(np.argmin(np.where(free, cost[0], np.inf)), X.shape)
    best = _dp_reference(free, cost, start, moves=moves)
    idx = [tuple(np.rint(c / h).astype(int)) for c in cells]
    assert idx[0] == start and all(free[c] for c in idx)
    total = sum(cost[t][c] for t, c in enumerate(idx))
    assert total == pytest.approx(best)
    # each step (and the last back to the start) within its moves: the Chebyshev distance
    for a, b in zip(idx, idx[1:] + idx[:1]):
        assert max(abs(a[0] - b[0]), abs(a[1] - b[1])) <= moves
    assert not free[tuple(np.rint(np.array([0.6, 0.6]) / h).astype(int))]   # the disc's cell is avoided
    if room is not None and moves == 2:   # a roomy cell in reach: the wait moves there, at more tracking cost
        plain = [tuple(np.rint(c / h).astype(int))
                 for c in route_module._grid_path(geometry, full, reach, ref, np.full(5, margin))]
        assert waits.sum() == 1 and cramped[plain[1]] and not cramped[idx[1]]
        assert sum(track[t][c] for t, c in enumerate(idx)) > sum(track[t][c] for t, c in enumerate(plain))


@given(st.lists(st.booleans(), min_size=1, max_size=30), st.integers(0, 8))
def test_long_runs_keeps_the_cyclic_runs_longer_than_its_bound(flags, longest):
    flags = np.array(flags)
    P = len(flags)

    def run_length(i: int) -> int:
        """The length of the cyclic run of True through i, by walking both ways."""
        if flags.all():
            return P
        n = 1
        for way in (-1, 1):
            j = (i + way) % P
            while flags[j]:
                n, j = n + 1, (j + way) % P
        return n

    expected = [bool(f) and run_length(i) > longest for i, f in enumerate(flags)]
    assert route_module._long_runs(flags, longest).tolist() == expected


def test_route_option_is_checked_and_fails_clearly():
    with pytest.raises(ConfigError, match='route: must be "auto" or true or false'):
        CEC(Scenario.default(), route="yes")
    # no free cell at all: True fails naming the option, "auto" would track the reference
    sc = Scenario(obstacles=(Obstacle(center=(0.0, 0.0), radius=1.0),))
    with pytest.raises(ConfigError, match="route"):
        CEC(sc, horizon=2, route=True, risk=None, margin=2.9)
    assert CEC(Scenario.default(), horizon=2, route=True).route is not None   # forced where "auto" keeps r
    # the hybrid's value is of the errors from the reference: no route for it
    from trajtrack.controllers.hybrid import HybridSettings

    assert HybridSettings().cec.route is False
    with pytest.raises(ConfigError, match="route"):
        HybridSettings.make(route="auto")


def test_a_route_keeps_speed_in_hand_and_a_reaction_time_tube(course):
    # "auto": the route runs at most v_max − z·σ_1/Δ (the tracker can take back a
    # first-stage deviation in a step), and a routed CEC's tube grows for the reaction
    # steps; off a route the tube of CAP_STEPS steps, as before
    from trajtrack.controllers.cec_settings import CAP_STEPS
    from trajtrack.controllers.risk import reaction_steps

    ctrl = CEC(course, horizon=6)
    assert ctrl.design.routed and ctrl.design.cap_steps == reaction_steps(course) == 5
    z_sigma = ctrl.design.first_margin                               # z·σ_1 (no margin_base)
    assert ctrl.design.route_speed == pytest.approx(course.v_max - z_sigma / course.dt)
    assert ctrl.design.route_speed == pytest.approx(0.643, abs=1e-3)
    assert ctrl.design.margins[0, 4] > ctrl.design.margins[0, 1]             # the tube grows past two steps
    plain = CEC(course, horizon=6, route=False)
    assert not plain.design.routed and plain.design.cap_steps == CAP_STEPS and plain.route is None
    assert CEC(course, horizon=6, route=False, cap_steps=None).design.cap_steps == 5
    assert resolve(Scenario.default(), CECSettings(horizon=2)).cap_steps == CAP_STEPS
    # an explicit top speed is used as given, and must lie within the speed limits
    fast = CEC(course, horizon=2, route_speed=1.0)
    assert np.linalg.norm(np.diff(fast.route[:, :2], axis=0), axis=1).max() > ctrl.design.route_speed * course.dt
    for bad in (1.5, 0.05):
        with pytest.raises(ConfigError, match=r"route_speed: must be within the speed limits \[0.1, 1\]"):
            CEC(course, horizon=2, route_speed=bad)
    with pytest.raises(ConfigError, match='route_speed: must be "auto" or'):
        CEC(course, horizon=2, route_speed="fast")
    with pytest.raises(ConfigError, match='cap_steps: must be "auto", none or'):
        CEC(course, horizon=2, cap_steps="long")


def test_course2026_cec_keeps_clear_with_the_route(course, course_cec):
    # seed 0 (a tuning seed): CEC without the route cannot follow the reference through the
    # closed gaps and falls far behind; with it the run keeps its clearance and tracks
    res = simulate(course, course_cec, seed=0)
    assert not is_unsafe(res.metrics) and res.metrics["min_clearance"] > 0.02
    plain = simulate(course, CEC(course, route=False), seed=0).metrics
    assert plain.aligned.error_trans > 2 * res.metrics.aligned.error_trans


@pytest.mark.parametrize("seed", [1685, 1923])
def test_the_speed_reserve_and_reaction_tube_keep_the_former_failures_clear(course, course_cec, seed):
    # held-out seeds where the full-speed route with the two-step tube (and no guard of the
    # first step's risk) was unsafe: 1685 at the turn back by the (2.35, 0.95) disc, 1923 at
    # the corridor's entry (benchmarks/results/safety_course2026_cec.md before the speed reserve)
    former = simulate(course, CEC(course, route_speed=1.0, cap_steps=2, guard=0.0), seed=seed).metrics
    assert is_unsafe(former)
    now = simulate(course, course_cec, seed=seed).metrics
    assert not is_unsafe(now) and now["min_clearance"] > 0.03


def test_an_interrupt_during_the_route_solve_ends_the_build(course):
    # ipopt stops at a Ctrl-C and may keep it: the flag the SIGINT handler sets still ends
    # the build, instead of CEC going on without its route
    from trajtrack import interrupts

    with interrupts.catching_sigint():
        interrupts._pending.set()
        with pytest.raises(KeyboardInterrupt):
            CEC(course, horizon=2)
    assert interrupts.interrupted()                  # kept for the caller, but past history:
    assert CEC(course, horizon=2).route is not None  # a build after the block goes on


def test_a_route_whose_nlp_fails_falls_back_to_the_grid_path(course, monkeypatch):
    # no converged NLP: the grid's path, still around the closed gaps, rather than the reference
    monkeypatch.setattr(route_module, "_trajectory", lambda *args: None)
    with pytest.warns(UserWarning, match="grid's path"):
        ctrl = CEC(course, horizon=2)
    tube, p = ctrl.design.margins.max(axis=1), ctrl.route[:, :2]
    centers, radii = obstacle_arrays(course)
    assert np.all(np.linalg.norm(p[:, None] - centers, axis=-1) - radii >= tube[:4] - 1e-9)
    assert not crosses_closed_gap(course, p, ctrl.design.first_margin)
    assert np.all(np.abs(ctrl.route[:, 2]) <= np.pi)


def test_a_route_nlp_that_fails_from_a_nook_starts_again_from_room_to_turn(monkeypatch):
    # family map 6063: a figure-eight whose left lobe runs through a box. The grid's path
    # waits for it in a nook between the box and two discs, where no drivable path can turn
    # round with its nose clear: ipopt finds no route from there. The grid's path with turn
    # room waits in the open, and from it ipopt finds a route that keeps every row
    sc, s, d = _routed_design(6063)
    grids, routes = [], []
    grid_path, trajectory = route_module._grid_path, route_module._trajectory
    monkeypatch.setattr(route_module, "_grid_path", lambda *a: grids.append(grid_path(*a)) or grids[-1])
    monkeypatch.setattr(route_module, "_trajectory", lambda *a: routes.append(trajectory(*a)) or routes[-1])
    route, _ = plan_design_route(sc, s, d, CEC.weights_of(sc, s))
    assert len(grids) == 2 and routes[0] is None and routes[1] is route
    n = len(sc.obstacles)
    room = d.margins[:n, 0] + d.nose_length
    tube = d.margins.max(axis=1)
    refs = d.planned[:, :2]
    waits = route_module._long_runs(np.array([o.distance(refs, sc.robot_radius) < m
                                              for o, m in zip(sc.obstacles, tube)]).any(axis=0), d.cap_steps)
    assert waits.sum() > d.cap_steps

    def least_room(p):
        return (np.array([o.distance(p, sc.robot_radius) for o in sc.obstacles]) - room[:, None])[:, waits].min()

    assert least_room(grids[0]) < -0.1 and least_room(grids[1]) >= 0.0
    tol = route_module.ROW_TOL
    assert _steps_within_limits(sc, np.vstack([route, route[:1]]), d.route_speed, tol)
    clear = np.array([o.distance(route[:, :2], sc.robot_radius) for o in sc.obstacles])
    assert np.all(clear >= tube[:n, None] - tol)


def test_an_unconverged_route_nlp_is_the_route_where_its_iterate_keeps_every_row(monkeypatch):
    # tuning map 31: a figure-eight whose crossing runs between grown discs. ipopt may stop
    # unconverged (a restoration phase, an iteration limit) on an iterate that keeps every row
    # to ROW_TOL: that iterate is the route, drivable, not the grid's path, which runs into a
    # pocket and turns on the spot. Here ipopt's solution is moved ``miss`` m along x at one
    # state and reported unconverged, whatever this ipopt's own path to it
    import warnings

    sc, s, d = _routed_design(31)
    real, solved = route_module.ca.nlpsol, []

    class Unconverged:
        """ipopt (solved once), its solution moved by ``miss`` at x_0 and reported as not converged."""

        def __init__(self, *args, **kwargs):
            self.solver = real(*args, **kwargs)

        def __call__(self, **kw):
            if not solved:
                solved.append(np.asarray(self.solver(**kw)["x"], dtype=float).ravel())
            x = solved[0].copy()
            x[0] += miss
            return {"x": route_module.ca.DM(x)}

        def stats(self):
            return {"success": False}

    grid_path, paths = route_module._grid_path, []

    def once(*args):
        """The grid's path (step 1), found once."""
        paths[:] = paths or [grid_path(*args)]
        return paths[0]

    monkeypatch.setattr(route_module.ca, "nlpsol", Unconverged)
    monkeypatch.setattr(route_module, "_grid_path", once)
    monkeypatch.setattr(cec_design, "start_route", lambda sc, table, route, *args: route)   # one NLP: the cycle's
    tol = route_module.ROW_TOL
    for miss, routed in [(0.0, True), (0.5 * tol, True), (2 * tol, False)]:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            route, _ = plan_design_route(sc, s, d, CEC.weights_of(sc, s))
        assert sum("grid's path" in str(w.message) for w in caught) == (not routed)
        P = len(route)
        iterate = solved[0][:3 * P].reshape(P, 3).copy()
        iterate[0, 0] += miss
        assert np.array_equal(route[:, :2], iterate[:, :2]) == routed
        if routed:
            assert _steps_within_limits(sc, np.vstack([route, route[:1]]), d.route_speed, tol)
        tube = d.margins.max(axis=1)
        clear = np.array([o.distance(route[:, :2], sc.robot_radius) for o in sc.obstacles])
        assert np.all(clear >= tube[:len(sc.obstacles), None] - tol)


def _off_reference(shift: float) -> np.ndarray:
    """Positions p_0..p_N of the circle scenario below: x_0, then r_1..r_N moved ``shift`` m outwards."""
    sc = _clear_circle()
    ref = sc.ref(np.arange(1, sc.steps + 1))[:, :2]
    return np.vstack([sc.x0[:2], ref * (1 + shift / 1.5)])


def _clear_circle(obstacles=(Disc(center=(2.4, 2.4), radius=0.3),)) -> Scenario:
    return Scenario(reference=Circle(radius=1.5, period=20.0), obstacles=obstacles, x0=(1.5, 0.0, np.pi / 2))


def test_a_run_strays_past_the_bound_by_more_than_the_first_margin():
    sc = _clear_circle()
    d = resolve(sc, CECSettings(horizon=2))
    first = d.first_margin
    bound = lower_bound(sc, margin=first, cell=LOST_CELL).per_step
    assert bound < 0.05                       # the disc is off the circle: the bound is the grid's snap
    assert not strays(sc, d, _off_reference(0.0))
    assert not strays(sc, d, _off_reference(first - bound - 0.01))
    assert strays(sc, d, _off_reference(first + bound + 0.01))
    # through the disc, even on the reference: a disc on the circle makes the same path unsafe
    assert strays(_clear_circle((Disc(center=(0.0, 1.5), radius=0.2),)), d, _off_reference(0.0))


def test_cec_routes_where_its_rehearsal_is_lost():
    # family map 49 (a tuning map): no closed gap, but the 10-step plan falls behind (0.53 m
    # a step with seed 0's noise, 0.20 m on the route)
    sc = random_scenario(49)
    ctrl = CEC(sc, compiled=False)
    assert not resolve(sc, CECSettings.make(None, sc)).routed          # routed by its rehearsal, not by a gap
    assert ctrl.design.routed and ctrl.route is not None
    assert not crosses_closed_gap(sc, ctrl.design.planned[:, :2], ctrl.design.first_margin)
    plain = CEC(sc, compiled=False, route=False)
    assert plain.route is None
    # the rehearsal is the run of REHEARSAL_SEED on the planning model: lost, as strays says
    rehearsal = simulate(sc, plain, seed=REHEARSAL_SEED)
    assert strays(sc, plain.design, rehearsal.states[:, :2])
    run = simulate(sc, ctrl, seed=REHEARSAL_SEED)
    assert not run.metrics.unsafe and not strays(sc, ctrl.design, run.states[:, :2])
    assert run.metrics.aligned.error_trans / sc.steps < 0.5 * rehearsal.metrics.aligned.error_trans / sc.steps


@pytest.fixture(scope="module")
def cornered():
    """Family map 6132 and its CEC: the robot starts 0.16 m from a box's corner, facing its
    side, within the route's margins; the route's cycle passes 0.32 m behind it."""
    sc = random_scenario(6132)
    return sc, CEC(sc)


def test_the_first_period_runs_from_the_start_onto_the_route(cornered):
    # the first period from x_0: within the control limits, out of the margins it starts in
    # within the steps it takes to turn and drive clear, never into an obstacle, and on the
    # cycle by the period's end; CEC's windows follow it, then the cycle
    sc, ctrl = cornered
    P, route, first, d = sc.period_steps, ctrl.route, ctrl.route_start, ctrl.design
    tol = route_module.ROW_TOL
    assert first.shape == (P, 3) and np.array_equal(first[0], np.asarray(sc.x0))
    assert np.linalg.norm(route[0, :2] - first[0, :2]) > 0.3
    assert _steps_within_limits(sc, np.vstack([first, route[:1]]), d.route_speed, tol)
    n = len(sc.obstacles)
    clear = np.array([o.distance(first[:, :2], sc.robot_radius) for o in sc.obstacles])
    short = (clear < d.margins.max(axis=1)[:n, None] - tol).any(axis=0)
    turn_and_go = int(np.ceil(np.pi / (sc.omega_max * sc.dt))) + 2
    assert short[0] and not short[turn_and_go:].any() and clear.min() > 0
    assert np.linalg.norm(first[-1, :2] - route[-1, :2]) < tol
    T = ctrl.settings.horizon
    same = lambda a, b: np.allclose(a[:, :2], b[:, :2]) and np.allclose(np.cos(a[:, 2] - b[:, 2]), 1.0)
    assert same(ctrl.reference_window(0), first[:T + 1])
    assert same(ctrl.reference_window(P - 1), np.vstack([first[-1:], route[:T]]))
    for t in (P, P + 3, 2 * P + 1):
        assert same(ctrl.reference_window(t), np.vstack([route, route])[t % P:t % P + T + 1])
    for t in (0, P - 1, P):
        assert np.all(np.abs(np.diff(ctrl.reference_window(t)[:, 2])) <= sc.omega_max * sc.dt + tol)


def test_cec_drives_out_of_a_corner_along_the_first_period(cornered):
    # with seed 1001's noise, CEC tracking the cycle from there turned one way and the other,
    # standing 20 steps, until the noise carried it into the box; along the first period it
    # turns and drives clear
    sc, ctrl = cornered
    short = sc.replace(steps=30)
    run = simulate(short, ctrl, seed=1001)
    assert not run.metrics.unsafe
    assert np.mean(run.controls[:10, 0]) > 0.2
    assert np.linalg.norm(run.states[10:30, :2] - ctrl.route_start[10:30, :2], axis=1).mean() < 0.3


def test_a_first_period_whose_nlp_does_not_converge_leaves_the_cycle_from_its_start(monkeypatch):
    # ipopt stops short on the first period's NLP (here: reported so): its iterate is not
    # taken, whatever rows its slacks keep; the cycle is tracked from its own start, with a warning
    sc, s, d = _routed_design(6132)
    real, calls = route_module.ca.nlpsol, []

    class SecondFails:
        def __init__(self, *args, **kwargs):
            self.solver, self.n = real(*args, **kwargs), len(calls)
            calls.append(self)

        def __call__(self, **kw):
            return self.solver(**kw)

        def stats(self):
            return {"success": self.n == 0 and self.solver.stats()["success"]}

    monkeypatch.setattr(route_module.ca, "nlpsol", SecondFails)
    with pytest.warns(UserWarning, match="from its own start"):
        route, first = plan_design_route(sc, s, d, CEC.weights_of(sc, s))
    assert len(calls) == 2 and first is route


@given(st.floats(-10.0, 10.0))
def test_the_smooth_gate_bounds_the_hinge_from_above_within_half_its_width(a):
    gate = float(route_module.smooth_gate(a))
    assert max(0.0, a) <= gate <= max(0.0, a) + route_module.GATE_WIDTH / 2 + 1e-12


def test_the_route_nlps_converge_where_the_noses_kink_made_ipopt_cycle(monkeypatch):
    # tuning map 2: with the nose's length gate max(0, 1 − v/v_n) as in CEC's plan, ipopt
    # stops at its iteration cap on both the cycle's and the first period's NLP, its steps
    # crossing the kink and back; the route's smooth gate lets both converge
    sc, s, d = _routed_design(2)
    real, solvers = route_module.ca.nlpsol, []

    def recorded(*args, **kwargs):
        solvers.append(real(*args, **kwargs))
        return solvers[-1]

    monkeypatch.setattr(route_module.ca, "nlpsol", recorded)
    route, first = plan_design_route(sc, s, d, CEC.weights_of(sc, s))
    assert len(solvers) == 2 and all(x.stats()["success"] for x in solvers)
    assert first is not route and np.array_equal(first[0], np.asarray(sc.x0))
