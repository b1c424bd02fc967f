"""Issue 11 in the scenario: the plant field, the robot's radius, reference phase, the
2026 edition's scenario files, and closed loops on the exact and MuJoCo plants."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from trajtrack import ConfigError, Obstacle, Scenario, simulate
from trajtrack.cli import main
from trajtrack.controllers import CEC, SimpleController
from trajtrack.controllers.gpi.settings import GPISettings
from trajtrack.controllers.hybrid import HybridSettings
from trajtrack.dynamics import exact_step, step
from trajtrack.experiments import load_config
from trajtrack.metrics import compute_metrics
from trajtrack.plants import MujocoParams
from trajtrack.problem import in_collision, outside_workspace
from trajtrack.references import REFERENCES, Circle, Lissajous
from trajtrack.simulate import noise_sequence

ROOT = Path(__file__).resolve().parents[1]
COURSE = ROOT / "examples/scenarios/course2026.toml"
COURSE_MUJOCO = ROOT / "examples/scenarios/course2026_mujoco.toml"

try:
    import mujoco  # noqa: F401
    HAVE_MUJOCO = True
except ImportError:
    HAVE_MUJOCO = False
needs_mujoco = pytest.mark.skipif(not HAVE_MUJOCO, reason="mujoco is not installed (pip install 'trajtrack[mujoco]')")


# ---------------------------------------------------------------- plant field
def test_plant_round_trips_through_dict_and_toml(tmp_path):
    sc = Scenario(plant="mujoco", plant_params=MujocoParams(kv=3.0), robot_radius=0.2)
    assert Scenario.from_dict(sc.to_dict()) == sc
    path = tmp_path / "s.toml"
    path.write_text(sc.to_toml())
    assert Scenario.from_toml(path) == sc
    assert sc.to_dict()["plant"]["kind"] == "mujoco" and sc.to_dict()["plant"]["mujoco"]["kv"] == 3.0
    assert Scenario().to_dict()["plant"] == {"kind": "euler"}    # a plant without parameters writes none
    assert sc.replace(plant="exact").plant_params is None          # a new plant takes its own defaults
    assert sc.replace(plant="exact").replace(plant="mujoco").plant_params == MujocoParams()
    assert Scenario.from_dict({"plant": "exact"}).plant == "exact"  # shorthand for [plant] kind = "exact"
    assert Scenario.from_dict({"plant": {"kind": "exact"}}).model == "exact"
    assert Scenario(plant="mujoco").model == "exact" and Scenario().model == "euler"


@pytest.mark.parametrize("data, field", [
    ({"plant": "rk4"}, "plant.kind"),
    ({"plant": {"kind": "rk4"}}, "plant.kind"),
    ({"plant": {"kind": "mujoco", "wheels": 2}}, "plant.wheels"),
    ({"plant": {"kind": "mujoco", "mujoco": {"wheelbase": 0.3}}}, "plant.mujoco.wheelbase"),
    ({"plant": {"kind": "mujoco", "mujoco": {"timestep": 0.003}}}, "plant.mujoco.timestep"),
    ({"robot_radius": -0.1}, "robot_radius"),
    ({"reference": {"phase": "x"}}, "reference.phase"),
])
def test_bad_plant_radius_and_phase_name_their_field(data, field):
    with pytest.raises(ConfigError) as exc:
        Scenario.from_dict(data)
    assert exc.value.field == field


# ---------------------------------------------------------------- robot radius
def test_a_collision_is_a_centre_within_disc_radius_plus_robot_radius():
    sc = Scenario(obstacles=(Obstacle((0.0, 0.0), 0.5),), x0=(2.0, 0.0, 0.0), robot_radius=0.3)
    p = np.array([[0.79, 0.0], [0.81, 0.0], [0.0, -0.7999], [0.45, 0.0]])
    assert in_collision(sc, p).tolist() == [True, False, True, True]
    assert in_collision(sc.replace(robot_radius=0.0), p).tolist() == [False, False, False, True]
    # the workspace test stays on the centre
    assert not outside_workspace(sc, np.array([2.9, 2.9])) and outside_workspace(sc, np.array([3.01, 0.0]))
    states = np.array([[2.0, 0.0, 0.0], [0.79, 0.0, 0.0], [0.81, 0.0, 0.0]])
    m = compute_metrics(sc, states, np.zeros((3, 3)), np.zeros((2, 2)), np.zeros(2), np.zeros(2))
    assert m["collisions"] == 1


def test_a_start_inside_an_inflated_disc_is_refused():
    with pytest.raises(ConfigError) as exc:
        Scenario(obstacles=(Obstacle((0.0, 0.0), 0.5),), x0=(0.7, 0.0, 0.0), robot_radius=0.3)
    assert exc.value.field == "x0" and "robot_radius" in exc.value.problem
    Scenario(obstacles=(Obstacle((0.0, 0.0), 0.5),), x0=(0.7, 0.0, 0.0))


def test_cec_keeps_the_centre_out_of_the_inflated_discs():
    sc = Scenario(robot_radius=0.25, steps=60)
    res = simulate(sc, CEC(sc), seed=0)
    assert res.metrics["collisions"] == 0
    centers = np.array([o.center for o in sc.obstacles])
    d = np.linalg.norm(res.states[:, None, :2] - centers, axis=-1)
    assert d.min() > 0.5 + 0.25


# ---------------------------------------------------------------- phase
@pytest.mark.parametrize("kind", sorted(REFERENCES))
def test_phase_shifts_every_reference_and_round_trips(kind):
    base = REFERENCES[kind](period=20.0)
    shifted = REFERENCES[kind](period=20.0, phase=3.5)
    t = np.linspace(0.0, 40.0, 33)
    np.testing.assert_allclose(shifted.states(t), base.states(t + 3.5), atol=1e-12)
    sc = Scenario(reference=shifted, obstacles=(), x0=(0.0, 0.0, 0.0))
    assert Scenario.from_dict(sc.to_dict()).reference == shifted


def test_phase_zero_is_the_reference_bit_for_bit():
    t = np.arange(100) * 0.5
    assert np.array_equal(Lissajous(phase=0.0).states(t), Lissajous().states(t))
    assert np.array_equal(Circle(period=10.0, phase=2.5).states(t), Circle(period=10.0).states(t + 2.5))


# ---------------------------------------------------------------- the 2026 edition
def test_course2026_is_the_issue_s_scenario():
    sc = Scenario.from_toml(COURSE)
    assert sc.dt == 0.5 and sc.steps == 240 and sc.period_steps == 100
    assert sc.plant == "exact" and sc.robot_radius == 0.3
    assert sc.x0 == pytest.approx((0.2507, 0.4974, 1.0975), abs=1e-4)
    np.testing.assert_allclose(sc.x0, sc.ref(2), atol=1e-15)     # two steps ahead of r_0, its heading
    a = 2 * math.pi / 50
    t = np.arange(100) * 0.5
    np.testing.assert_allclose(sc.reference_table[:, :2], np.column_stack([2 * np.sin(a * t), 2 * np.sin(2 * a * t)]),
                               atol=1e-12)
    assert [(o.center, o.radius) for o in sc.obstacles] == [((2.35, 0.95), 0.5), ((-2.35, -0.95), 0.5),
                                                              ((1.0, 0.0), 0.5), ((-1.0, 0.0), 0.5)]
    assert (sc.v_min, sc.v_max, sc.omega_min, sc.omega_max) == (0.1, 1.0, -1.0, 1.0)
    assert sc.workspace == (-3.0, 3.0, -3.0, 3.0) and sc.sigma == (0.04, 0.04, 0.004)
    w = sc.weights
    assert (w.Q, w.q, w.R, w.gamma, w.heading_cost) == ((10.0, 10.0), 10.0, (0.1, 0.1), 0.95, "(1-cos)^2")
    # the gaps between inflated discs are about 5 cm
    gap = math.dist((1.0, 0.0), (2.35, 0.95)) - 2 * (0.5 + 0.3)
    assert 0.04 < gap < 0.06
    mj = Scenario.from_toml(COURSE_MUJOCO)
    assert mj.plant == "mujoco" and mj.replace(plant="exact") == sc


def test_course2026_carries_the_settings_the_readme_reports():
    # `trajtrack compare --config course2026.toml` runs GPI and the hybrid with the file's
    # [controller.*] tables: GPI's value on a uniform 0.1 m grid (4 nodes across the 0.4 m
    # corridor at the origin), the hybrid's solved with q ×¼
    sc, options = load_config(COURSE)
    assert sc == Scenario.from_toml(COURSE) and set(options) == {"gpi", "hybrid"}
    gpi = GPISettings.make(None, **options["gpi"]).solver
    hybrid = HybridSettings.make(None, **options["hybrid"])
    for grid in (gpi.grid, hybrid.gpi.grid):
        assert grid.spacing == "uniform" and (grid.nx, grid.ny, grid.extent) == (61, 61, 3.0)
        assert 2 * grid.extent / (grid.nx - 1) == pytest.approx(0.1)
    corridor = 2 * 1.0 - 2 * (0.5 + sc.robot_radius)
    assert corridor == pytest.approx(0.4)
    assert gpi.margin == hybrid.gpi.margin == 0.02
    assert hybrid.cec.weights == dataclasses.replace(sc.weights, q=sc.weights.q / 4) and hybrid.value_weight == 2.0
    assert hybrid.cec.risk_weight == 1000.0 == hybrid.option("risk_weight")


# ---------------------------------------------------------------- closed loops
def test_exact_plant_steps_exact_step_with_the_seeded_noise():
    sc = Scenario(plant="exact", steps=30)
    res = simulate(sc, SimpleController(sc), seed=3)
    euler = simulate(sc.replace(plant="euler"), SimpleController(sc), seed=3)
    w = res.states[1:] - exact_step(res.states[:-1], res.controls, sc.dt)
    w[:, 2] = (w[:, 2] + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(w, noise_sequence(sc, 3, 30), atol=1e-12)
    assert not np.array_equal(res.states, euler.states)


def test_cec_plans_with_the_exact_model():
    sc = Scenario(plant="exact")
    ctrl = CEC(sc)
    ctrl(0, np.array(sc.x0))
    plan = ctrl.plan
    nxt = plan.states[1:, :2]
    np.testing.assert_allclose(nxt, exact_step(plan.states[:-1], plan.controls, sc.dt)[:, :2], atol=1e-4)  # solver tol
    assert np.abs(nxt - step(plan.states[:-1], plan.controls, sc.dt)[:, :2]).max() > 1e-3  # not Euler's


@needs_mujoco
def test_a_short_mujoco_closed_loop():
    sc = Scenario.from_toml(COURSE_MUJOCO).replace(steps=20)
    a = simulate(sc, CEC(sc), seed=0)
    b = simulate(sc, CEC(sc), seed=0)
    assert np.array_equal(a.states, b.states)                    # deterministic
    assert a.metrics["steps"] == 20 and np.all(np.isfinite(a.states))
    err = np.linalg.norm(a.states[1:, :2] - a.refs[1:, :2], axis=1)
    assert err.mean() < 0.5


def test_missing_mujoco_is_exit_2_and_one_line(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "mujoco", None)             # `import mujoco` raises ImportError
    assert main(["run", "--config", str(COURSE_MUJOCO), "--out", str(tmp_path / "a")]) == 2
    assert main(["compare", "--plant", "mujoco", "--seeds", "1", "--controllers", "simple",
                 "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["trajtrack: error: plant: MuJoCo is not installed: pip install 'trajtrack[mujoco]'"] * 2
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_plant_flag_overrides_the_scenario(tmp_path, capsys):
    import json

    assert main(["run", "--controller", "simple", "--plant", "exact", "--out", str(tmp_path / "r")]) == 0
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    ref = simulate(Scenario(plant="exact"), SimpleController(Scenario()), seed=0).metrics
    assert m["aligned"]["error_trans"] == pytest.approx(ref["aligned"]["error_trans"], rel=1e-12)
    assert main(["run", "--plant", "rk4"]) == 2
