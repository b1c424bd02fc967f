"""Plants: what a command does to the robot. Kinematic unicycles (Euler, exact) and a
MuJoCo differential-drive robot, all with ``reset(x0)`` and ``step(u, w=None) -> pose``.
Importing this package does not import ``mujoco``; building a MujocoPlant does."""

from .kinematic import KinematicPlant
from .mujoco import MujocoParams, MujocoPlant, mujoco_xml

__all__ = ["KinematicPlant", "MujocoParams", "MujocoPlant", "mujoco_xml"]
