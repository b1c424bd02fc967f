"""A differential-drive robot in MuJoCo as a plant: the command (v, ω) becomes
wheel-speed set points, MuJoCo integrates a chassis on two driven wheels and a caster at
a physics step of a few ms over each Δ, and the pose is read from the simulated body.

The model (MJCF) is generated from :class:`MujocoParams` by :func:`mujoco_xml`; nothing
is kept by hand beside it. ``mujoco`` (PyPI, ``pip install 'trajtrack[mujoco]'``) is
imported only when a model is compiled, so this module imports without it.

Frames and conventions. The pose (x, y, θ) is that of the chassis body's frame, whose
origin is the midpoint of the wheel axle (the point a unicycle model describes: it moves
along the heading without side slip) at axle height; θ is the yaw of the body's x axis
(forward), wrapped to [−π, π). Wheels are hinges about the body's +y axis (left), the
left wheel at +track/2: ω_l,r = (v ∓ ω·track/2) / wheel_radius.

The model. A free-floating chassis box; two wheels on hinges, each a cylinder that
carries the wheel's mass and inertia but no contact, with a sphere of the wheel's radius
as its tyre (one contact point: a cylinder's rim contacts scrub when the robot turns on
the spot and cost ≈ 14 % of the commanded turn); one velocity actuator per wheel,
torque = kv·(ω_set − ω) within ±torque_limit, set point within ±wheel_speed_limit; a
rear caster sphere whose low friction wins over the floor's (``priority``); the obstacles
as static geoms OBSTACLE_HEIGHT tall (each shape's :meth:`~trajtrack.shapes.Shape.mujoco_geom`). Implicit-fast integration (the actuators'
damping is integrated implicitly) with elliptic friction cones (pyramidal cones are
anisotropic: a robot not aligned with the world axes veered ≈ 0.01 rad a step).
"""

from __future__ import annotations

import math
from typing import Any, Iterable

import numpy as np

from .. import validation as check
from ..dynamics import wrap
from ..errors import ConfigError
from ..shapes import Disc, Shape
from .params import PREFIX, MujocoParams

MISSING = "MuJoCo is not installed: pip install 'trajtrack[mujoco]'"


#: Obstacle cylinders' height (m); their contact only matters for physics.
OBSTACLE_HEIGHT = 0.5
#: Rotor inertia of each wheel's motor reflected through its gearbox (kg·m²).
WHEEL_ARMATURE = 0.01
#: Time the robot is left to settle on its wheels and caster once per plant (s).
SETTLE_TIME = 1.0


def import_mujoco():
    """The ``mujoco`` module, or ConfigError("plant", MISSING) naming the extra to install."""
    try:
        import mujoco
    except ImportError:
        raise ConfigError("plant", MISSING) from None
    return mujoco


def _obstacle_shapes(obstacles: Iterable[Any]) -> tuple[Shape, ...]:
    """Obstacle shapes from shapes or from (cx, cy, r) disc triples."""
    out = []
    for i, ob in enumerate(obstacles):
        if isinstance(ob, Shape):
            out.append(ob)
            continue
        triple = tuple(ob) if isinstance(ob, (tuple, list, np.ndarray)) else ()
        if len(triple) != 3 or not all(isinstance(t, (int, float, np.floating)) and math.isfinite(t) for t in triple) \
                or triple[2] <= 0:
            raise ConfigError(f"obstacles[{i}]", f"must be a shape or (cx, cy, r) with r > 0, got {check.shown(ob)}")
        out.append(Disc((float(triple[0]), float(triple[1])), float(triple[2])))
    return tuple(out)


def _f(x: float) -> str:
    return repr(float(x))


def mujoco_xml(params: MujocoParams, obstacles: Iterable[Any] = ()) -> str:
    """The MJCF of the robot on a floor with ``obstacles`` (shapes, or (cx, cy, r) discs in
    m) as static geoms OBSTACLE_HEIGHT tall, generated from ``params``."""
    p = params
    obs = _obstacle_shapes(obstacles)
    length, width, height = p.chassis_size
    rw, hw = p.wheel_radius, 0.5 * p.wheel_width
    caster_x = -(p.axle_offset + 0.5 * length) + p.caster_radius
    caster_z = p.caster_radius - rw  # its bottom on the floor when the wheels are
    floor_friction = f"{_f(p.friction)} 0.005 0.0001"
    cylinders = "\n".join(f"    {o.mujoco_geom(f'obstacle{i}', OBSTACLE_HEIGHT, '0.8 0.3 0.3 1')}"
                          for i, o in enumerate(obs))
    assets = "\n".join(f"    {a}" for a in (o.mujoco_asset(f"obstacle{i}", OBSTACLE_HEIGHT) for i, o in enumerate(obs))
                       if a)
    assets = f"  <asset>\n{assets}\n  </asset>\n" if assets else ""
    wheels = "\n".join(
        f'''      <body name="{side}_wheel" pos="0 {_f(sign * p.track_width / 2)} 0">
        <joint name="{side}" type="hinge" axis="0 1 0" armature="{_f(WHEEL_ARMATURE)}"/>
        <geom name="{side}_wheel" type="cylinder" size="{_f(rw)} {_f(hw)}" euler="{_f(math.pi / 2)} 0 0"
              mass="{_f(p.wheel_mass)}" contype="0" conaffinity="0" rgba="0.1 0.1 0.1 1"/>
        <geom name="{side}_tyre" type="sphere" size="{_f(rw)}" mass="0" friction="{floor_friction}" rgba="0 0 0 0"/>
      </body>''' for side, sign in (("left", 1), ("right", -1)))
    limit = f'forcerange="{_f(-p.torque_limit)} {_f(p.torque_limit)}" ' \
            f'ctrlrange="{_f(-p.wheel_speed_limit)} {_f(p.wheel_speed_limit)}"'
    return f'''<mujoco model="trajtrack_diffdrive">
  <!-- generated by trajtrack.plants.mujoco.mujoco_xml from {p!r} -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(p.timestep)}" integrator="implicitfast" cone="elliptic" gravity="0 0 -9.81"/>
{assets}  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" friction="{floor_friction}" rgba="0.9 0.9 0.9 1"/>
{cylinders}
    <body name="chassis" pos="0 0 {_f(rw)}">
      <freejoint name="root"/>
      <geom name="chassis" type="box" size="{_f(length / 2)} {_f(width / 2)} {_f(height / 2)}"
            pos="{_f(-p.axle_offset)} 0 0" mass="{_f(p.chassis_mass)}" rgba="0.2 0.4 0.8 1"/>
      <geom name="caster" type="sphere" size="{_f(p.caster_radius)}" pos="{_f(caster_x)} 0 {_f(caster_z)}"
            mass="0" priority="1" friction="{_f(p.caster_friction)} 0 0" rgba="0.5 0.5 0.5 1"/>
{wheels}
    </body>
  </worldbody>
  <actuator>
    <velocity name="left" joint="left" kv="{_f(p.kv)}" {limit}/>
    <velocity name="right" joint="right" kv="{_f(p.kv)}" {limit}/>
  </actuator>
</mujoco>
'''


def _yaw(quat: np.ndarray) -> float:
    """Yaw (rad) of a unit quaternion (w, x, y, z): the heading of the body's x axis."""
    w, x, y, z = quat
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _yaw_quat(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


class MujocoPlant:
    """The robot of ``params`` in MuJoCo among ``obstacles`` (shapes or (cx, cy, r) discs),
    stepped by commands (v, ω) held for ``dt`` s, starting at pose ``x0``.

    ``step(u, w)`` sets the wheel-speed set points, runs dt / timestep physics steps
    (mj_step with nstep, one call), then adds the noise w by moving the body (see
    :meth:`shift`) and returns the pose. Deterministic: the same commands and noise give
    the same poses. ``model`` and ``data`` are the MuJoCo objects.
    """

    def __init__(self, params: MujocoParams | None = None, dt: float = 0.5, obstacles: Iterable[Any] = (),
                 x0: Iterable[float] = (0.0, 0.0, 0.0)) -> None:
        self.params = params if params is not None else MujocoParams()
        if not isinstance(self.params, MujocoParams):
            raise ConfigError(PREFIX, "must be MujocoParams")
        dt = check.positive("dt", dt)
        n = dt / self.params.timestep
        if dt <= 0 or abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1:
            raise ConfigError(f"{PREFIX}.timestep", f"must divide dt = {dt} s, got {self.params.timestep} s")
        self.dt = float(dt)
        self.substeps = int(round(n))
        self.obstacles = _obstacle_shapes(obstacles)
        mujoco = import_mujoco()
        self._mj = mujoco
        self.xml = mujoco_xml(self.params, self.obstacles)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self._settled = self._settle()
        self.reset(x0)

    def _settle(self) -> tuple[float, np.ndarray]:
        """Height and level attitude (yaw removed) of the robot at rest on the floor, found
        once away from every obstacle, so that a reset starts in equilibrium."""
        mj, m, d = self._mj, self.model, self.data
        far = max((max(map(abs, o.bounds())) for o in self.obstacles), default=0.0) + 10.0
        mj.mj_resetData(m, d)
        d.qpos[0] = far
        d.ctrl[:] = 0.0
        mj.mj_step(m, d, nstep=max(1, int(round(SETTLE_TIME / self.params.timestep))))
        quat = np.array(d.qpos[3:7])
        level = np.empty(4)
        mj.mju_mulQuat(level, _yaw_quat(-_yaw(quat)), quat)
        return float(d.qpos[2]), level / np.linalg.norm(level)

    def reset(self, x0: Iterable[float]) -> np.ndarray:
        """Place the chassis at pose x0 = (x, y, θ), at rest on its wheels; returns the pose."""
        x0 = np.asarray(x0, dtype=float).reshape(3)
        if not np.all(np.isfinite(x0)):
            raise ConfigError("x0", f"must be finite, got {x0.tolist()}")
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        z, level = self._settled
        d.qpos[0:3] = (x0[0], x0[1], z)
        quat = np.empty(4)
        mj.mju_mulQuat(quat, _yaw_quat(float(x0[2])), level)
        d.qpos[3:7] = quat
        d.qvel[:] = 0.0
        d.ctrl[:] = 0.0
        mj.mj_forward(m, d)
        return self.pose

    @property
    def pose(self) -> np.ndarray:
        """(x, y, θ) of the chassis frame (axle midpoint), θ wrapped."""
        q = self.data.qpos
        return np.array([q[0], q[1], wrap(_yaw(q[3:7]))])

    def shift(self, w: np.ndarray) -> None:
        """Add the noise w = (δx, δy, δθ) to the body's pose: translate it by (δx, δy) and
        turn it by δθ about the vertical through the axle midpoint, turning its world-frame
        velocity with it (so it keeps rolling along its wheels, no side slip is injected).
        Wheel angles, speeds and the actuators' state are untouched."""
        w = np.asarray(w, dtype=float).reshape(3)
        mj, m, d = self._mj, self.model, self.data
        d.qpos[0] += w[0]
        d.qpos[1] += w[1]
        quat = np.empty(4)
        mj.mju_mulQuat(quat, _yaw_quat(float(w[2])), np.array(d.qpos[3:7]))
        d.qpos[3:7] = quat / np.linalg.norm(quat)
        c, s = math.cos(w[2]), math.sin(w[2])
        vx, vy = d.qvel[0], d.qvel[1]
        d.qvel[0], d.qvel[1] = c * vx - s * vy, s * vx + c * vy  # free joint: linear velocity in world frame
        mj.mj_forward(m, d)

    def step(self, u: Iterable[float], w: Iterable[float] | None = None) -> np.ndarray:
        """Hold the command u = (v, ω) for dt s of physics, add the noise w (if given) to the
        resulting pose, and return the pose (x, y, θ)."""
        u = np.asarray(u, dtype=float).reshape(2)
        if not np.all(np.isfinite(u)):
            raise ConfigError("u", f"must be finite, got {u.tolist()}")
        self.data.ctrl[:] = self.params.wheel_speeds(u)  # clamped to ±wheel_speed_limit by MuJoCo
        self._mj.mj_step(self.model, self.data, nstep=self.substeps)
        if w is not None:
            self.shift(w)
        return self.pose


def mujoco_plant(scenario: Any) -> MujocoPlant:
    """The MuJoCo plant of ``scenario``: its ``plant_params`` (MujocoParams), ``dt``, obstacles and ``x0``."""
    return MujocoPlant(scenario.plant_params, scenario.dt, scenario.obstacles, scenario.x0)
