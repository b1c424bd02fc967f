"""The MuJoCo differential-drive plant (issue 11) and the kinematic plants beside it."""

import math
import sys

import numpy as np
import pytest

from trajtrack import Scenario
from trajtrack.controllers import SimpleController
from trajtrack.dynamics import exact_step, step, wrap
from trajtrack.errors import ConfigError
from trajtrack.plants import KinematicPlant, MujocoParams, MujocoPlant, mujoco_xml
from trajtrack.plants.mujoco import MISSING
from trajtrack.scenario import Obstacle

try:
    import mujoco
except ImportError:  # the plant's own tests need it; the params' do not
    mujoco = None
needs_mujoco = pytest.mark.skipif(mujoco is None, reason="mujoco is not installed (pip install 'trajtrack[mujoco]')")

DT = 0.5


# ------------------------------------------------------------------ params
def test_defaults_are_valid_and_round_trip_through_a_table():
    p = MujocoParams()
    assert p.timestep == 0.005 and p.wheel_radius == 0.0975 and p.track_width == 0.33
    assert MujocoParams.from_dict(p.to_dict()) == p
    assert MujocoParams.from_dict({}) == p
    q = MujocoParams.from_dict({"wheel_radius": 0.1, "chassis_size": [0.4, 0.3, 0.1], "kv": 3})
    assert q.wheel_radius == 0.1 and q.chassis_size == (0.4, 0.3, 0.1) and q.kv == 3.0
    assert 0.25 < p.footprint_radius < 0.3


@pytest.mark.parametrize("changes, field", [
    ({"wheel_radius": 0.0}, "plant.mujoco.wheel_radius"),
    ({"wheel_radius": -0.1}, "plant.mujoco.wheel_radius"),
    ({"chassis_mass": float("nan")}, "plant.mujoco.chassis_mass"),
    ({"kv": True}, "plant.mujoco.kv"),
    ({"torque_limit": "2"}, "plant.mujoco.torque_limit"),
    ({"friction": 0}, "plant.mujoco.friction"),
    ({"caster_friction": 2.0}, "plant.mujoco.caster_friction"),
    ({"timestep": 0.0}, "plant.mujoco.timestep"),
    ({"timestep": 0.1}, "plant.mujoco.timestep"),
    ({"track_width": 0.04}, "plant.mujoco.track_width"),
    ({"chassis_size": (0.4, 0.3)}, "plant.mujoco.chassis_size"),
    ({"chassis_size": (0.4, -0.3, 0.1)}, "plant.mujoco.chassis_size[1]"),
    ({"chassis_size": (0.4, 0.3, 0.25)}, "plant.mujoco.chassis_size"),
    ({"caster_radius": 0.2}, "plant.mujoco.caster_radius"),
    ({"axle_offset": -0.01}, "plant.mujoco.axle_offset"),
    ({"axle_offset": 0.3}, "plant.mujoco.axle_offset"),
    ({"wheel_speed_limit": math.inf}, "plant.mujoco.wheel_speed_limit"),
])
def test_bad_params_name_their_field(changes, field):
    with pytest.raises(ConfigError) as exc:
        MujocoParams(**changes)
    assert exc.value.field == field


def test_from_dict_refuses_unknown_keys_by_name():
    with pytest.raises(ConfigError) as exc:
        MujocoParams.from_dict({"wheel_radius": 0.1, "wheelbase": 0.3})
    assert exc.value.field == "plant.mujoco.wheelbase" and "track_width" in exc.value.problem
    with pytest.raises(ConfigError) as exc:
        MujocoParams.from_dict([1, 2])
    assert exc.value.field == "plant.mujoco"


def test_wheel_speeds_from_v_and_omega():
    p = MujocoParams()
    np.testing.assert_allclose(p.wheel_speeds([1.0, 0.0]), [1 / 0.0975] * 2)
    np.testing.assert_allclose(p.wheel_speeds([0.0, 1.0]), [-0.165 / 0.0975, 0.165 / 0.0975])
    assert p.wheel_speeds(np.zeros((4, 2))).shape == (4, 2)


def test_xml_is_generated_from_the_params_with_one_cylinder_per_disc():
    xml = mujoco_xml(MujocoParams(wheel_radius=0.11), [(1.0, 2.0, 0.5), Obstacle((-2.0, -2.0), 0.4)])
    assert 'name="obstacle0"' in xml and 'name="obstacle1"' in xml and "obstacle2" not in xml
    assert 'size="0.11"' in xml  # the tyres
    with pytest.raises(ConfigError) as exc:
        mujoco_xml(MujocoParams(), [(0.0, 0.0, -1.0)])
    assert exc.value.field == "obstacles[0]"


def test_missing_mujoco_is_one_config_error_naming_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # makes `import mujoco` raise ImportError
    with pytest.raises(ConfigError) as exc:
        MujocoPlant(MujocoParams(), DT)
    assert exc.value.field == "plant" and exc.value.problem == MISSING
    assert str(exc.value) == "plant: MuJoCo is not installed: pip install 'trajtrack[mujoco]'"
    mujoco_xml(MujocoParams())  # the model text needs no MuJoCo


# ------------------------------------------------------------------ kinematic plants
def test_kinematic_plants_are_the_dynamics_functions():
    u, w = np.array([0.7, -0.4]), np.array([0.01, 0.02, -0.003])
    x0 = np.array([0.5, -1.0, 3.0])
    assert np.array_equal(KinematicPlant("euler", DT, x0).step(u, w), step(x0, u, DT, w))
    assert np.array_equal(KinematicPlant("exact", DT, x0).step(u, w), exact_step(x0, u, DT, w))
    with pytest.raises(ConfigError) as exc:
        KinematicPlant("rk4", DT)
    assert exc.value.field == "plant"


# ------------------------------------------------------------------ the MuJoCo plant
@needs_mujoco
def test_the_generated_mjcf_parses():
    model = mujoco.MjModel.from_xml_string(mujoco_xml(MujocoParams(), [(1.0, 2.0, 0.5), (-2, -2, 0.5)]))
    assert model.nu == 2 and model.njnt == 3 and model.opt.timestep == 0.005
    assert model.ngeom == 1 + 2 + 2 + 2 * 2  # floor, discs, chassis + caster, wheels + tyres
    np.testing.assert_allclose(model.actuator_forcerange, [[-2, 2], [-2, 2]])


@needs_mujoco
def test_reset_places_the_body_at_rest_at_the_pose():
    plant = MujocoPlant(MujocoParams(), DT, x0=(0.3, -0.2, 3.5))
    np.testing.assert_allclose(plant.pose, [0.3, -0.2, wrap(3.5)], atol=1e-12)
    assert np.all(plant.data.qvel == 0)
    np.testing.assert_allclose(plant.reset((1.0, 2.0, -1.0)), [1.0, 2.0, -1.0], atol=1e-12)
    # at rest it stays where it was put
    np.testing.assert_allclose(plant.step((0.0, 0.0)), [1.0, 2.0, -1.0], atol=1e-6)


@needs_mujoco
@pytest.mark.parametrize("v", [0.3, 1.0, -0.5])
@pytest.mark.parametrize("heading", [0.0, 2.0, -2.5])
def test_straight_driving_moves_v_dt_forward(v, heading):
    """Also: the same in every direction (elliptic friction cones; pyramidal ones made a
    robot not aligned with the world axes veer by ≈ 0.01 rad a step)."""
    plant = MujocoPlant(MujocoParams(), DT, x0=(0.0, 0.0, heading))
    first = plant.step((v, 0.0))
    # from rest the torque limit costs the first step some distance (≈ v²/2a)
    assert 0.6 * abs(v) * DT < np.hypot(*first[:2]) < abs(v) * DT
    before = plant.pose
    after = plant.step((v, 0.0))
    d = after[:2] - before[:2]
    along = d @ [math.cos(heading), math.sin(heading)]
    assert along == pytest.approx(v * DT, rel=0.01)  # at speed: within 1 %
    assert abs(d @ [-math.sin(heading), math.cos(heading)]) < 1e-4
    assert abs(wrap(after[2] - heading)) < 1e-3


@needs_mujoco
@pytest.mark.parametrize("timestep", [0.002, 0.005])
@pytest.mark.parametrize("om", [1.0, -0.6, 0.3])
def test_turning_on_the_spot_rotates_omega_dt(om, timestep):
    plant = MujocoPlant(MujocoParams(timestep=timestep), DT, x0=(0.5, 0.5, 1.0))
    plant.step((0.0, om))
    before = plant.pose
    after = plant.step((0.0, om))
    assert wrap(after[2] - before[2]) == pytest.approx(om * DT, rel=0.02)
    assert np.hypot(*(after[:2] - [0.5, 0.5])) < 0.01  # the axle midpoint stays put


def _euler_commands(sc):
    """Commands of the proportional tracker closed around the noise-free Euler unicycle."""
    ctrl = SimpleController(sc)
    x = np.array(sc.x0)
    us = []
    for t in range(sc.steps):
        us.append(ctrl(t, x))
        x = step(x, us[-1], sc.dt)
    return np.array(us)


@needs_mujoco
def test_a_240_step_run_stays_near_the_kinematic_path():
    """Open loop on commands from the Euler model (default scenario, discs left out so the
    body cannot catch on them): the MuJoCo path stays within 0.4 m of the exact unicycle's
    (measured with mujoco 4.0.1: max 0.19 m, mean 0.10 m over 120 s and 53 m of track; heading
    within 0.094 rad), and each step’s
    motion is within 5 mm mean, 2 cm max of the exact model’s from the same pose (measured:
    1.8 mm mean, 12.6 mm max, the first step from rest)."""
    sc = Scenario.default()
    us = _euler_commands(sc)
    assert len(us) == 240
    plant = MujocoPlant(MujocoParams(), sc.dt, x0=sc.x0)
    xm = np.array([plant.pose] + [plant.step(u) for u in us])
    xk = [np.array(sc.x0)]
    for u in us:
        xk.append(exact_step(xk[-1], u, sc.dt))
    xk = np.array(xk)
    dev = np.linalg.norm(xm[:, :2] - xk[:, :2], axis=1)
    assert dev.max() < 0.4
    assert np.abs(wrap(xm[:, 2] - xk[:, 2])).max() < 0.2
    one = np.linalg.norm(exact_step(xm[:-1], us, sc.dt)[:, :2] - xm[1:, :2], axis=1)
    assert one.mean() < 0.005 and one.max() < 0.02


@needs_mujoco
def test_same_commands_give_the_same_poses():
    rng = np.random.default_rng(3)
    us = np.column_stack([rng.uniform(0, 1, 30), rng.uniform(-1, 1, 30)])
    ws = rng.normal(size=(30, 3)) * [0.04, 0.04, 0.004]
    obstacles = [(1.0, 2.0, 0.5)]
    a = MujocoPlant(MujocoParams(), DT, obstacles, x0=(1.5, 0.0, math.pi / 2))
    b = MujocoPlant(MujocoParams(), DT, obstacles, x0=(1.5, 0.0, math.pi / 2))
    run_a = np.array([a.step(u, w) for u, w in zip(us, ws)])
    run_b = np.array([b.step(u, w) for u, w in zip(us, ws)])
    a.reset((1.5, 0.0, math.pi / 2))
    run_a2 = np.array([a.step(u, w) for u, w in zip(us, ws)])
    assert np.array_equal(run_a, run_b) and np.array_equal(run_a, run_a2)


@needs_mujoco
def test_noise_shifts_the_pose_and_the_motion_follows_the_new_heading():
    x0 = (0.0, 0.0, 0.0)
    a, b = MujocoPlant(MujocoParams(), DT, x0=x0), MujocoPlant(MujocoParams(), DT, x0=x0)
    a.step((0.6, 0.0))
    b.step((0.6, 0.0))
    w = np.array([0.03, -0.02, 0.3])
    clean, noisy = a.step((0.6, 0.0)), b.step((0.6, 0.0), w)
    np.testing.assert_allclose(noisy[:2], clean[:2] + w[:2], atol=1e-9)
    assert wrap(noisy[2] - clean[2]) == pytest.approx(w[2], abs=1e-9)
    # the velocity was turned with the body: it keeps rolling straight along θ + 0.3
    before = b.pose
    after = b.step((0.6, 0.0))
    d = after[:2] - before[:2]
    assert abs(d @ [-math.sin(before[2]), math.cos(before[2])]) < 1e-3
    assert d @ [math.cos(before[2]), math.sin(before[2])] == pytest.approx(0.3, rel=0.01)


@needs_mujoco
def test_discs_are_solid_for_the_body():
    """Driving at a disc: the chassis stops against the cylinder instead of passing through."""
    plant = MujocoPlant(MujocoParams(), DT, obstacles=[Obstacle((1.0, 0.0), 0.3)], x0=(0.0, 0.0, 0.0))
    for _ in range(8):
        x = plant.step((0.5, 0.0))
    assert x[0] < 1.0 - 0.3 - 0.1  # the front of the box (0.13 m ahead of the axle) is at the disc


@needs_mujoco
def test_timestep_must_divide_dt_and_commands_must_be_finite():
    with pytest.raises(ConfigError) as exc:
        MujocoPlant(MujocoParams(timestep=0.003), 0.5)
    assert exc.value.field == "plant.mujoco.timestep"
    with pytest.raises(ConfigError) as exc:
        MujocoPlant(MujocoParams(), 0.5001)
    assert exc.value.field == "plant.mujoco.timestep"
    assert MujocoPlant(MujocoParams(), 0.5).substeps == 100
    plant = MujocoPlant(MujocoParams(timestep=0.002), 0.5)
    assert plant.substeps == 250
    with pytest.raises(ConfigError):
        plant.step((float("nan"), 0.0))
