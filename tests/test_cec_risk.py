"""Noise-aware CEC (issue #9): margins from σ and the geometry, the reaction nose, and what
they buy on seeds where the fixed-margin CEC stood by a disc and was carried in."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from trajtrack import ConfigError, Scenario, simulate
from trajtrack.controllers.risk import position_spread, reaction_nose, reaction_steps
from trajtrack.controllers.settings import default_risk
from trajtrack.problem import gaps

from conftest import cec_on_reference as CEC

ROOT = Path(__file__).resolve().parents[1]
FIXED = dict(risk=None, nose=0.03, midpoint=False, guard=0.0)   # the CEC of before issue #9


@pytest.fixture(scope="module")
def sc() -> Scenario:
    return Scenario.default()


def test_spread_reaction_steps_and_nose(sc):
    # σ = 0.04 m per step: √n·σ plus the (small) heading walk carried at v_max
    s = position_spread(sc, np.array([1, 2, 4]))
    assert s[0] == pytest.approx(0.04)
    assert s[1] == pytest.approx(math.sqrt(2 * 0.04 ** 2 + (0.5 * 0.004) ** 2))
    assert np.all(np.diff(s) > 0)
    # |ω| ≤ 1 rad/s, Δ = 0.5 s: a quarter turn takes ⌈π/2 / 0.5⌉ = 4 steps, then one to move
    assert reaction_steps(sc) == 5
    z = norm.isf(default_risk(sc))
    s1, s5 = position_spread(sc, np.array([1, 5]))
    assert reaction_nose(sc, z) == pytest.approx(z * (s5 - s1))
    assert default_risk(sc) == pytest.approx(1 / (1000 * 240))


def test_risk_margins_and_their_report(sc):
    c = CEC(sc, horizon=6)
    z = norm.isf(default_risk(sc))
    assert c.design.z == pytest.approx(z) and c.design.risk == pytest.approx(default_risk(sc))
    assert c.design.margins.shape == (len(sc.obstacles) + 4, 6) and c.design.mid_margins.shape == (2, 6)
    assert c.design.margins[:, 0] == pytest.approx(z * 0.04, rel=1e-4)        # first stage: one step of noise
    assert c.design.mid_margins[:, 0] == pytest.approx(z * 0.02, rel=1e-3)    # its midpoint: half of it
    two = z * position_spread(sc, np.array([2]))[0]
    # later stages: two steps, capped halfway between the first stage's margin and half the
    # narrowest gap (the discs are 0.5 m from the walls)
    assert two > 0.25
    assert c.design.margins[0, 1:] == pytest.approx(0.5 * (z * 0.04 + 0.25), rel=1e-4)
    assert c.design.nose_length == pytest.approx(reaction_nose(sc, z))
    assert c.design.nose_speed == pytest.approx(z * 0.04 / sc.dt)            # moving z·σ per step outruns the noise
    fixed = CEC(sc, horizon=3, **FIXED)
    assert fixed.design.margins == pytest.approx(np.full((6, 3), 0.12)) and fixed.design.nose_length == 0.03
    assert fixed.design.nose_speed == 0.0


def test_gap_cap_keeps_a_narrow_gap_open():
    sc = Scenario.from_toml(ROOT / "examples" / "scenarios" / "figure8_discs.toml")
    g = gaps(sc)
    assert g[0] == pytest.approx(0.4) and g[1] == pytest.approx(0.4)
    c = CEC(sc, horizon=4)
    assert np.all(c.design.margins[:2, 1:] < 0.2) and np.all(c.design.margins[:2, 0] < 0.2)   # the gap stays open
    assert np.all(CEC(sc, horizon=4, gap_cap=False).design.margins[:2, 1:] > 0.2)


def test_gap_cap_ignores_a_gap_the_first_stage_closes():
    # course2026: the (±2.35, ±0.95) discs' 5 cm gaps (to (±1, 0) and past them to the side
    # walls) are closed by the 0.18 m first stage, so their tube grows as in the open
    # (0.25 m); the (±1, 0) discs' narrowest open gap is the 0.4 m corridor between them,
    # which caps them at ½(0.178 + 0.2)
    sc = Scenario.from_toml(ROOT / "examples" / "scenarios" / "course2026.toml")
    m1 = 0.178
    g = gaps(sc)
    assert g[0] == pytest.approx(0.0) and g[2] == pytest.approx(0.0513, abs=1e-3)
    g_open = gaps(sc, wider_than=2 * m1)
    assert g_open[2] == pytest.approx(0.4) and g_open[3] == pytest.approx(0.4) and g_open[0] > 1.0
    c = CEC(sc, horizon=3, route=False)
    assert c.design.margins[:, 0] == pytest.approx(np.full(8, m1), abs=1e-3)
    two = c.design.z * position_spread(sc, np.array([2]))[0]
    assert c.design.margins[:2, 1:] == pytest.approx(np.full((2, 2), two))
    assert c.design.margins[2:4, 1:] == pytest.approx(np.full((2, 2), 0.5 * (c.design.margins[2, 0] + 0.2)))


def test_figure8_scenario_is_trackable():
    sc = Scenario.from_toml(ROOT / "examples" / "scenarios" / "figure8_discs.toml")
    assert len(sc.obstacles) >= 3
    t = np.linspace(0, sc.reference.period, 2001)
    assert np.linalg.norm(sc.reference.velocity(t), axis=1).max() < sc.v_max
    omega = np.diff(np.unwrap(sc.reference_table[:, 2])) / sc.dt
    assert np.abs(omega).max() < sc.omega_max
    x0 = np.array(sc.x0[:2])
    assert all(np.linalg.norm(x0 - o.center) > o.radius for o in sc.obstacles)


@pytest.mark.parametrize("option, value", [
    ("risk", 0.0), ("risk", 0.7), ("risk", True), ("risk", "high"), ("cap_steps", -1), ("nose", "long"),
    ("nose_speed", -1.0), ("margin_base", -0.1), ("risk_weight", -1.0), ("midpoint", 1), ("gap_cap", "no"),
    ("slack_quad", -2.0), ("guard", 0.5), ("guard", -1.0), ("guard", "on"),
])
def test_bad_risk_options(sc, option, value):
    with pytest.raises(ConfigError) as exc:
        CEC(sc, horizon=3, **{option: value})
    assert exc.value.field == option


def test_risk_cost_builds_and_runs(sc):
    c = CEC(sc, horizon=5, risk_weight=100.0)
    r = simulate(sc, c, seed=0, steps=20)
    assert r.metrics["solver"]["fallback_plan"] + r.metrics["solver"]["fallback_safe"] == 0


@pytest.mark.parametrize("seed", [119, 181])
def test_default_keeps_clear_where_the_fixed_margin_stood_into_a_disc(sc, seed):
    # seeds of issue #9 (from 100–299, neither tuning nor held-out seeds) where the fixed-margin
    # CEC stopped by the (1, 2) disc, turned on the spot and the noise carried it in
    assert simulate(sc, CEC(sc, **FIXED), seed=seed).metrics["collisions"] > 0
    m = simulate(sc, CEC(sc), seed=seed).metrics
    assert m["collisions"] == m["path_collisions"] == 0 and m["min_clearance"] > 0.02


def test_guard_window_keeps_a_chord_out_of_a_disc(sc):
    # seed 1700's step 211: 0.099 m from the (1, 2) disc after standing by it, heading down-left;
    # a full step's chord cuts 2 cm into the disc, standing still is far safer
    c = CEC(sc, horizon=4)
    state = np.array([1.597, 1.95, -2.294])
    window = c.guard.window(state, np.array([1.0, 1.0]))
    assert window is not None and window[0] == 0.0 and window[1] < 0.2
    assert c.guard.window(state, np.array([0.0, 1.0])) is None            # standing is allowed
    assert c.guard.window(np.array(sc.x0), np.array([1.0, 0.0])) is None   # its chord is clear
    assert CEC(sc, horizon=4, guard=0.0).guard.window(state, np.array([1.0, 1.0])) is None


def test_guard_moves_a_plan_that_stands_within_the_first_margin(sc):
    # 0.1 m outside the (−2, −2) disc, inside the first margin (z·σ_1 ≈ 0.18 m): standing lets
    # the noise carry the robot in (Φ(−0.1/σ) a step), a step away is within ε
    c = CEC(sc, horizon=4)
    (cx, cy), grown = sc.obstacles[0].center, sc.obstacles[0].radius + sc.robot_radius
    assert 0.1 < c.guard.margin == pytest.approx(float(c.design.margins[:, 0].max()))
    window = c.guard.window(np.array([cx + grown + 0.1, cy, 0.0]), np.array([0.0, 0.0]))     # facing away
    assert window is not None and 0.0 < window[0] < window[1] == sc.v_max
    # facing the disc standing is the least risky; driving past at full speed, no slower step
    # is imposed; and beyond the margin nothing is
    assert c.guard.window(np.array([cx + grown + 0.1, cy, math.pi]), np.array([0.0, 0.0])) is None
    assert c.guard.window(np.array([cx + grown + 0.1, cy - 0.3, math.pi / 2]), np.array([1.0, 0.0])) is None
    assert c.guard.window(np.array([cx + grown + 0.5, cy, 0.0]), np.array([0.0, 0.0])) is None


def test_guard_solves_again_with_the_first_speed_in_its_window(sc):
    # seed 1700's step 211 (as above): a plan whose first step (1, 1) cuts the (1, 2) disc is
    # solved again once, v_0 bounded to the window, and the step it then takes is clear
    from trajtrack.dynamics import advance
    from trajtrack.problem import segment_is_clear

    c = CEC(sc, horizon=4)
    state = np.array([1.597, 1.95, -2.294])
    window = c.guard.window(state, np.array([1.0, 1.0]))
    _, p = c._step_parameters(211, state)
    v0, lbx, ubx = c.layout.speed(0), c._bounds[0], c._bounds[1]
    seen = []

    def solve(guess):
        seen.append((lbx[v0], ubx[v0]))
        return c._solve(c._solvers[0], guess, p)[0]

    w, guarded = c.guard.guarded(state, c.layout.uniform(state, 1.0, 1.0, 0.0), c.layout, c._bounds, solve)
    assert guarded and seen == [window]
    assert (lbx[v0], ubx[v0]) == (sc.v_min, sc.v_max)          # the bounds are the scenario's again
    u = w[c.layout.control(0)]
    assert window[0] - 1e-9 <= u[0] <= window[1] + 1e-9
    assert segment_is_clear(sc, state[:2], advance(state, u, sc.dt, sc.model)[:2])
    assert not segment_is_clear(sc, state[:2], advance(state, np.array([1.0, 1.0]), sc.dt, sc.model)[:2])
