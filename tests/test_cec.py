"""The CEC controller: its NLP, tracking, constraints, failure chain, reuse and options."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from trajtrack import ConfigError, Scenario, Weights, simulate
from trajtrack.controllers import REGISTRY
from trajtrack.dynamics import step, to_error, wrap
from trajtrack.problem import obstacle_arrays, stage_cost, state_cost
from trajtrack.references import Circle

from conftest import cec_on_reference as CEC


@pytest.fixture(scope="module")
def sc() -> Scenario:
    return Scenario.default()


@pytest.fixture(scope="module")
def ctrl(sc: Scenario) -> CEC:
    return CEC(sc)


def test_registered():
    from trajtrack.controllers import CEC as registered

    assert REGISTRY["cec"] is registered


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_plan_follows_package_dynamics(sc, solver):
    c = CEC(sc, solver=solver, max_iter=50)        # a cold start: converged, not capped
    x = np.array([0.5, -0.3, 2.0])
    c(7, x)
    assert c.status == "ok"
    states, controls = c.plan
    assert states.shape == (c.settings.horizon + 1, 3) and controls.shape == (c.settings.horizon, 2)
    np.testing.assert_allclose(states[0], x, atol=1e-8)
    nxt = step(states[:-1], controls, sc.dt)
    np.testing.assert_allclose(nxt[:, :2], states[1:, :2], atol=1e-6)
    np.testing.assert_allclose(wrap(nxt[:, 2] - states[1:, 2]), 0.0, atol=1e-6)
    assert np.all(controls >= sc.u_min - 1e-7) and np.all(controls <= sc.u_max + 1e-7)


def test_solvers_agree(sc):
    x = sc.ref(30) + np.array([0.1, -0.1, 0.2])  # near the reference: one clear optimum
    plans = []
    for solver in ("fatrop", "ipopt"):
        c = CEC(sc, solver=solver)
        c(30, x)
        plans.append(c.plan.controls)
    np.testing.assert_allclose(plans[0], plans[1], atol=1e-3)


def test_tracks_circle_without_noise(sc):
    circle = sc.replace(reference=Circle(radius=1.5, period=50.0), obstacles=(), x0=(1.3, -0.2, 1.3))
    r = simulate(circle, CEC(circle), noise=False, steps=100)
    err = np.linalg.norm(r.states[1:, :2] - r.refs[1:, :2], axis=1)
    assert err[10:].max() < 0.02
    assert np.abs(wrap(r.states[11:, 2] - r.refs[11:, 2])).max() < 0.05
    assert r.metrics["solver"]["ok"] == 100


def test_plan_keeps_clear_of_obstacles(sc, ctrl):
    centers, radii = obstacle_arrays(sc)
    # Heading straight at the disc at (-2, -2) while the reference passes inside it.
    for t, x in [(55, (-2.0, -1.2, -math.pi / 2)), (56, (-1.3, -2.0, math.pi)), (20, (1.0, 1.2, math.pi / 2))]:
        ctrl.reset()
        ctrl(t, np.array(x))
        assert ctrl.status in ("ok", "retried")
        p = ctrl.plan.states[1:, :2]
        d = np.linalg.norm(p[:, None, :] - centers, axis=-1)
        assert np.all(d >= radii + ctrl.settings.margin - 1e-6)
        x0, x1, y0, y1 = sc.workspace
        assert np.all((p[:, 0] >= x0 + ctrl.settings.margin - 1e-6) & (p[:, 0] <= x1 - ctrl.settings.margin + 1e-6))
        assert np.all((p[:, 1] >= y0 + ctrl.settings.margin - 1e-6) & (p[:, 1] <= y1 - ctrl.settings.margin + 1e-6))


def test_default_scenario_run_is_safe(sc, ctrl):
    r = simulate(sc, ctrl, seed=3, steps=120)
    m = r.metrics
    assert m["collisions"] == 0 and m["out_of_bounds"] == 0 and m["path_collisions"] == 0
    assert m["solver"]["ok"] >= 110 and m["solver"]["ok"] + m["solver"]["capped"] + m["solver"]["retried"] == 120
    assert m["aligned"]["error_trans"] < 15.0


def test_heading_branch_does_not_matter(sc, ctrl):
    ctrl.reset()
    u1 = ctrl(40, np.array([0.2, -1.0, 3.1]))
    ctrl.reset()
    u2 = ctrl(40, np.array([0.2, -1.0, 3.1 - 2 * math.pi]))
    np.testing.assert_allclose(u1, u2, atol=1e-5)


def test_solver_is_built_once(sc):
    c = CEC(sc, horizon=5)
    simulate(sc, c, seed=0, steps=15)
    assert c.n_builds == 1 and c.build_time_s > 0
    rebuilt = CEC(sc, horizon=5, rebuild_every_step=True)
    r = simulate(sc, rebuilt, seed=0, steps=5)
    assert rebuilt.n_builds == 6
    assert r.metrics["solver"]["ok"] == 5


def test_iteration_cap_is_retried_with_other_solver(sc):
    r = simulate(sc, CEC(sc, max_iter=1, cold_max_iter=0), seed=0, steps=20)
    assert r.metrics["solver"] == {"ok": 0, "retried": 20, "capped": 0, "guarded": 0, "restarted": 0, "fallback_plan": 0, "fallback_safe": 0}
    assert r.metrics["collisions"] == 0


def test_a_cold_start_is_solved_at_the_cold_cap(sc):
    x0 = np.array(sc.x0, dtype=float)
    short, long_primary = CEC(sc, max_iter=3), CEC(sc, max_iter=300, cold_max_iter=0)
    u = short(0, x0)
    assert short.status == "ok"                            # 3 iterations would not do: see below
    np.testing.assert_array_equal(u, long_primary(0, x0))  # the same solver from the same cold guess
    np.testing.assert_array_equal(short.plan.states, long_primary.plan.states)
    without = CEC(sc, max_iter=3, cold_max_iter=0)
    without(0, x0)
    assert without.status != "ok"


def test_failed_warm_solves_restart_from_a_cold_guess(sc):
    r = simulate(sc, CEC(sc, max_iter=1, retry_max_iter=1), seed=0, steps=6)
    assert r.status == ("ok",) + ("restarted",) * 5 and r.metrics["collisions"] == 0
    c, cold = CEC(sc, max_iter=1, retry_max_iter=1), CEC(sc, max_iter=300, cold_max_iter=0)
    c(0, r.states[0])
    u = c(1, r.states[1])
    assert c.status == "restarted"
    np.testing.assert_array_equal(u, cold(1, r.states[1]))     # the cold solver from a cold guess
    np.testing.assert_array_equal(r.controls[1], u)


def test_no_plan_means_safe_stop(sc):
    r = simulate(sc, CEC(sc, max_iter=1, retry_max_iter=1, cold_max_iter=0), seed=0, steps=8)
    assert r.metrics["solver"]["fallback_safe"] == 8
    assert np.all(r.controls[:, 0] == 0.0)
    assert np.all(np.abs(r.controls[:, 1]) > 0)  # turning toward the reference


@pytest.mark.parametrize("guard", [0.0, 3.0])
def test_infeasible_start_falls_back_to_plan_then_safe(sc, guard):
    c = CEC(sc, soft=False, max_iter=50, guard=guard)   # a cold start: converged, not capped
    u0 = c(0, np.array(sc.x0))
    assert c.status == "ok"
    plan = c.plan
    np.testing.assert_allclose(u0, plan.controls[0])
    # Inside the margin of the disc at (1, 2), facing its centre: no feasible hard plan.
    trapped = np.array([1.0, 1.45, math.pi / 2])
    for k in range(1, c.settings.horizon):
        u = c(k, trapped)
        assert c.status == "fallback_plan"
        if guard == 0.0:
            np.testing.assert_allclose(u, plan.controls[k])
        else:       # within the first margin the guard keeps the step's risk down: well short of the disc 5 cm ahead
            assert u[1] == plan.controls[k, 1] and u[0] <= plan.controls[k, 0] and u[0] * sc.dt < 0.05
    u = c(c.settings.horizon, trapped)
    assert c.status == "fallback_safe" and u[0] == 0.0
    assert c.plan is plan
    # the plan is used up: the next solve starts cold, not from that plan shifted on
    cold = CEC(sc, soft=False, max_iter=50, guard=guard)
    np.testing.assert_array_equal(c._shifted_guess(trapped), cold._shifted_guess(trapped))
    c.reset()
    assert c.plan is None


def test_non_finite_state_gives_safe_stop(sc):
    c = CEC(sc, horizon=4)
    for state in ([np.nan, 0.0, 0.0], [0.0, 0.0, np.inf]):
        u = c(0, np.array(state))
        assert c.status == "fallback_safe"
        assert u[0] == 0.0 and np.all(np.isfinite(u))


def test_soft_constraints_recover_from_margin(sc):
    c = CEC(sc)
    c(0, np.array([1.0, 1.45, math.pi / 2]))       # 0.05 m from the disc, deep in the 0.18 m margin:
    assert c.status in ("ok", "retried")           # fatrop may give up there, ipopt does not
    d = np.linalg.norm(c.plan.states[1:, :2] - np.array([1.0, 2.0]), axis=1)
    assert np.all(d > 0.5)


def test_weights(sc):
    assert CEC(sc).weights == Weights(Q=(32.0, 32.0), q=0.5, R=(0.01, 0.01))
    own = Weights(q=0.3)
    assert CEC(sc, weights=own, horizon=3).weights is own


@pytest.mark.parametrize("option, value", [
    ("horizon", 0), ("horizon", 2.5), ("horizon", True), ("solver", "snopt"), ("weights", "heavy"),
    ("margin", -0.1), ("margin", math.nan), ("max_iter", 0), ("retry_max_iter", -3), ("cold_max_iter", -1), ("retry", "yes"),
    ("terminal_weight", -1.0), ("nose", -0.2), ("lag", -0.5), ("slack_weight", 0.0), ("soft", 1), ("rebuild_every_step", None),
    ("obstacle_form", "cubic"), ("restart", 0),
])
def test_bad_options(sc, option, value):
    with pytest.raises(ConfigError) as exc:
        CEC(sc, **{option: value})
    assert exc.value.field == option


def test_pickle_round_trip_gives_the_same_run(sc):
    import pickle

    c = CEC(sc, horizon=5)
    c(0, np.array(sc.x0))                          # a warm start and a plan travel too
    clone = pickle.loads(pickle.dumps(c))
    assert clone.settings == c.settings and clone.settings.horizon == 5 and clone.weights == c.weights and clone.n_builds == c.n_builds
    a, b = simulate(sc, c, seed=1, steps=40), simulate(sc, clone, seed=1, steps=40)
    np.testing.assert_allclose(a.states, b.states, atol=1e-9)
    assert a.status == b.status


def test_lag_delays_the_reference(sc):
    c0, c1 = CEC(sc, horizon=3, lag=0.0), CEC(sc, horizon=3, lag=1.0)
    for t in (1, 30, 99):
        np.testing.assert_allclose(c1.reference_window(t), c0.reference_window(t - 1), atol=1e-12)


@pytest.mark.parametrize("seed", [7, 13])
def test_default_avoids_discs_where_warm_starts_cut_the_margin(sc, seed):
    # seeds where a warm-started plan settled in a penalised local minimum inside the margin
    # (at other settings) and the robot then touched the disc at (−2, −2)
    assert simulate(sc, CEC(sc), seed=seed).metrics["collisions"] == 0
    assert simulate(sc, CEC(sc, restart=True), seed=seed).metrics["collisions"] == 0


@pytest.mark.parametrize("restart, f_alt, s_alt, taken", [
    (True, 50.0, 0.03, True),        # cheaper, less slack
    (True, 50.0, 0.05, True),        # cheaper, as much slack
    (True, 50.0, 0.07, False),       # cheaper, more slack
    (True, 150.0, 0.0, False),       # dearer
    (True, None, None, False),       # no neutral solve converged
    (False, 50.0, 0.0, False),       # not asked for
])
def test_restart_keeps_a_neutral_solve_that_is_cheaper_with_no_more_slack(sc, restart, f_alt, s_alt, taken):
    c = CEC(sc, restart=restart)
    x = np.array(sc.x0, dtype=float)
    c(0, x)
    warm, alt = c._guess.copy(), c._guess.copy()
    warm[c.layout.inputs(2).start + 2] = 0.05              # stage 2's centre slack, objective 100
    if s_alt is not None:
        alt[c.layout.inputs(3).start + 2] = s_alt
    calls = []

    def neutral(i, state, p):
        calls.append(i)
        return None if f_alt is None else (alt, f_alt)

    c._solve = lambda solver, guess, p: ((warm, 100.0), False, None)
    c._neutral_solve = neutral
    _, p = c._step_parameters(1, x)
    u, status = c._solved(0, x, c._shifted_guess(x), p)
    assert calls == ([0] if restart else []) and status == "ok"
    np.testing.assert_array_equal(c._guess, alt if taken else warm)


@pytest.mark.parametrize("i, order", [(0, [0, 1]), (1, [1])])
def test_a_neutral_solve_tries_the_solver_then_the_other_warm_ones(sc, i, order):
    """From the neutral guess, solver i then the other warm solvers, until one converges
    (an iterate stopped at a cap is not kept, however clear its first step)."""
    c = CEC(sc)
    x = np.array(sc.x0, dtype=float)
    c(0, x)
    _, p = c._step_parameters(1, x)
    real, seen = c._solvers, []

    def solver(j, converges):
        def solve(guess, p):
            seen.append(j)
            np.testing.assert_array_equal(guess, c._restart_guess(x))
            w, f, _ = real[j](guess, p)
            return w, f, converges
        return solve

    c._solvers = [solver(0, False), solver(1, True), solver(2, True)]
    w, f = c._neutral_solve(i, x, p)
    want, f_want, converged = real[order[-1]](c._restart_guess(x), p)
    assert converged and seen == order and f == f_want
    np.testing.assert_array_equal(w, want)
    c._solvers = [solver(0, False), solver(1, False), solver(2, True)]
    assert c._neutral_solve(0, x, p) is None


def test_restart_leaves_a_local_minimum_of_the_warm_start():
    """figure8_discs, seed 1541, step 159: from the shifted guess the plan's first step uses
    0.12 m of slack by a disc (the run with the defaults touches it); from the neutral guess
    fatrop stops short and ipopt converges to a plan over 5× cheaper, with less slack, which
    the step takes."""
    from pathlib import Path

    from trajtrack.controllers import make_controller

    fig8 = Scenario.from_toml(Path(__file__).resolve().parents[1] / "examples" / "scenarios" / "figure8_discs.toml")
    c = make_controller("cec", fig8)
    run = simulate(fig8, c, seed=1541)
    assert run.metrics["collisions"] > 0
    c.reset()
    for t in range(159):
        c(t, run.states[t])
    x = run.states[159]
    _, p = c._step_parameters(159, x)
    _, _, stopped = c._solve(c._solvers[0], c._shifted_guess(x), p)     # stopped at the cap, resumed
    (w, f), _, _ = c._solve(c._solvers[0], stopped, p)
    assert c.layout.slacks(w)[0, 0] > 0.1
    assert c._solve(c._solvers[0], c._restart_guess(x), p)[0] is None
    alt, f_alt = c._neutral_solve(0, x, p)
    want, f_want, converged = c._solvers[1](c._restart_guess(x), p)
    assert converged and f_alt == f_want and f_alt < f / 5 and c._max_slack(alt) < c._max_slack(w)
    c.settings = dataclasses.replace(c.settings, restart=True)     # the same warm start, restart on
    c(159, x)
    assert c.status == "ok"
    np.testing.assert_array_equal(c._guess, alt)


def test_squared_obstacle_form_also_keeps_plans_clear(sc):
    c = CEC(sc, obstacle_form="squared", risk=None, nose=0.03, midpoint=False, max_iter=50)  # the fixed-margin form: the
    # start is 0.05 m from the disc, inside the risk margins, where fatrop fails and ipopt retries
    c(0, np.array([1.0, 1.45, math.pi / 2]))
    d = np.linalg.norm(c.plan.states[1:, :2] - np.array([1.0, 2.0]), axis=1)
    assert c.status == "ok" and np.all(d > 0.5)


@pytest.mark.parametrize("form", ["1-cos", "(1-cos)^2"])
def test_nlp_objective_is_the_discounted_stage_cost(sc, form):
    """The NLP's objective at any point equals Σ γ^k (ℓ(e_k, u_k) + ρ Σ_j c_j (s_kj + s_kj²)) +
    γ^T w_T (state part of ℓ)(e_T), with ℓ the problem's stage cost for either heading form,
    s_k stage k's slacks, one per point its rows read (centre, nose, midpoint), priced
    c = (1, 1/n, 1), n = 5 the default scenario's reaction steps."""
    scenario = sc.replace(weights=dataclasses.replace(sc.weights, heading_cost=form))
    c = CEC(scenario, horizon=4)
    T, w, s = 4, c.weights, c.settings
    rng = np.random.default_rng(1)
    assert c.layout.n_slacks == 3
    x, u, slack = rng.normal(size=(T + 1, 3)), rng.normal(size=(T, 2)), rng.uniform(0, 0.1, (T, 3))
    ref = c.reference_window(7)
    variables = np.concatenate([np.concatenate([x[k], u[k], slack[k]]) for k in range(T)] + [x[T]])
    np.testing.assert_array_equal(c.layout.slacks(variables), slack)
    got = float(c.objective(variables, c.parameters(x[0], ref)))
    e = to_error(x, ref)
    disc = w.gamma ** np.arange(T)
    price = np.array([1.0, 1.0 / 5, 1.0])
    want = (np.sum(disc * (stage_cost(e[:T], u, w) + s.slack_weight * ((slack + slack ** 2) @ price)))
            + w.gamma ** T * s.terminal_weight * state_cost(e[T], w))
    assert got == pytest.approx(want, rel=1e-12)


def test_settings_object_and_keyword_options_are_one_thing(sc):
    from trajtrack.controllers.cec import CEC as plain, CECSettings

    s = CECSettings(horizon=5, margin=0.1)
    c = plain(sc, settings=s, nose=0.0)
    assert c.settings == CECSettings(horizon=5, margin=0.1, nose=0.0) and c.settings == s.with_options(nose=0.0)
    with pytest.raises(ConfigError) as exc:
        plain(sc, settings=s, lookahead=0.03)
    assert exc.value.field == "option lookahead" and "nose" in exc.value.problem


def test_pickled_solvers_share_the_bounds(sc):
    import pickle

    clone = pickle.loads(pickle.dumps(CEC(sc, horizon=3)))
    lbx = clone._bounds[0]
    assert all(s._inputs[2] is lbx for s in clone._solvers)    # the guard's bound on v_0 reaches every solver


def test_buffered_solver_matches_function_call(sc):
    import casadi as ca

    c = CEC(sc, horizon=4, retry=False)
    c(0, np.array(sc.x0))
    state = np.array(sc.x0) + np.array([0.05, -0.05, 0.1])
    ref = c.reference_window(1)
    guess, p = c._shifted_guess(state), c.parameters(state, ref)
    args = [ca.DM(guess), ca.DM(p), *map(ca.DM, c._bounds), ca.DM(), ca.DM()]
    w, f, converged = c._solvers[0](guess, p)
    out = c._solvers[0].function.call(args)
    assert converged and np.array_equal(w, out[0].full().ravel()) and f == float(out[1])
    capped = CEC(sc, horizon=4, retry=False, max_iter=1)
    w, f, converged = capped._solvers[0](guess, p)
    assert not converged and np.all(np.isfinite(w)) and not np.array_equal(w, guess)
    with pytest.raises(RuntimeError, match="process failed"):   # error_on_fail: what tells the buffer
        capped._solvers[0].function.call(args)


def test_weights_are_parameters_so_a_weight_sweep_builds_once():
    from trajtrack.controllers import cec_problem

    sc = Scenario.default().replace(steps=12)
    a = CEC(sc, horizon=4, weights=Weights(Q=(8.0, 8.0), q=0.5, R=(0.01, 0.01)))
    b = CEC(sc, horizon=4, weights=Weights(Q=(30.0, 30.0), q=2.0, R=(0.1, 0.1)), terminal_weight=2.0)
    assert [s.function for s in a._solvers] == [s.function for s in b._solvers]      # one NLP, one library
    assert a._bounds[0] is not b._bounds[0]                                          # bounds of its own
    run_b = simulate(sc, b, seed=5)
    cec_problem._BUILT.clear()                                                       # b built on its own
    fresh = CEC(sc, horizon=4, weights=b.weights, terminal_weight=2.0)
    assert fresh._solvers[0].function is not a._solvers[0].function
    np.testing.assert_array_equal(simulate(sc, fresh, seed=5).states, run_b.states)
    assert not np.array_equal(simulate(sc, a, seed=5).states, run_b.states)          # the weights do act
    assert CEC(sc, horizon=5)._solvers[0].function is not a._solvers[0].function     # another NLP: built anew


def test_path_constraints_are_one_object_per_row():
    """CEC's path rows: per obstacle its centre, nose and midpoint rows, then the four sides;
    each row is the shape's distance (grown by the robot's radius) less its margin."""
    import casadi as ca

    from trajtrack.controllers.cec_nlp import Clearance, Points, path_constraints
    from trajtrack.shapes import Box, Disc

    sc = Scenario(robot_radius=0.1, obstacles=(Disc((-2.0, -2.0), 0.5), Box((1.0, 2.0), (0.6, 0.4), 0.3)))
    rows = path_constraints(sc, nose=True, midpoint=True)
    assert [(c.row, c.point) for c in rows] == [(0, "centre"), (0, "nose"), (0, "mid"), (1, "centre"), (1, "nose"),
                                               (1, "mid"), (2, "centre"), (3, "centre"), (4, "centre"), (5, "centre")]
    assert all(isinstance(c, Clearance) for c in rows) and rows[6].shape is sc.sides[0]
    assert len(path_constraints(sc, nose=False, midpoint=False)) == 2 + 4
    margins, mid = np.arange(12.0).reshape(6, 2) / 100, np.array([[0.03, 0.04], [0.05, 0.06]])
    p = {"centre": np.array([0.2, -1.0]), "nose": np.array([-1.0, -1.2]), "mid": np.array([0.9, 1.1])}
    at = Points(1, *(ca.DM(p[k]) for k in ("centre", "nose", "mid")), margins, mid)
    for c in rows:
        want = c.shape.distance(p[c.point][None], c.grow)[0] - {"centre": margins[c.row, 1], "nose": margins[c.row, 0],
                                                                 "mid": mid[c.row % 2, 1]}[c.point]
        got = float(c.expression(at, squared=False))
        assert got == pytest.approx(want, abs=1e-2) and got <= want + 1e-12     # a box's smooth form: conservative


def test_each_point_of_a_stage_has_a_slack_of_its_own(sc):
    """Stage 0's rows at the centre (and the workspace's sides), the nose and the midpoint
    are each relaxed by their own slack, and by no other (a nose that needs slack leaves
    every centre row as it is)."""
    from trajtrack.controllers.cec_nlp import path_constraints, row_points

    c = CEC(sc, horizon=4)
    points = row_points(bool(c.design.nose_length), c.settings.midpoint)
    assert points == ("centre", "nose", "mid") and c.layout.n_slacks == 3
    rows = path_constraints(sc, True, True)
    x = np.array(sc.x0)
    w = c.layout.uniform(x, 0.4, 0.2, 0.0)
    p = c.parameters(x, c.reference_window(0))[:c._n_p]
    base = c._first_rows(w, p).full().ravel()[3:]
    for j, point in enumerate(points):
        relaxed = w.copy()
        relaxed[c.layout.inputs(0).start + 2 + j] = 0.25
        np.testing.assert_array_equal(c.layout.slacks(relaxed)[0], np.eye(3)[j] * 0.25)
        moved = c._first_rows(relaxed, p).full().ravel()[3:] - base
        want = np.array([0.25 if r.point == point else 0.0 for r in rows])
        np.testing.assert_allclose(moved, want, atol=1e-12)


def test_the_nose_slack_costs_one_over_the_reaction_steps(sc):
    # n stages of a nose within s of its margin cost one stage of the centre within s:
    # n = ⌈(π/2)/(ω_max·Δ)⌉ + 1, 5 on the default scenario, 8 at ω_max = 0.5 rad/s
    from trajtrack.controllers.cec_nlp import slack_prices

    assert slack_prices(sc, ("centre", "nose", "mid")) == [1.0, 0.2, 1.0]
    slow = sc.replace(omega_min=-0.5, omega_max=0.5)
    assert slack_prices(slow, ("centre", "nose")) == [1.0, 0.125]
    assert slack_prices(slow, ("centre", "mid")) == [1.0, 1.0]
