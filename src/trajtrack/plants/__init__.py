"""Plants: what a command does to the robot. Kinematic unicycles (Euler, exact) and a
MuJoCo differential-drive robot, all with ``reset(x0)`` and ``step(u, w=None) -> pose``.
Importing this package does not import ``mujoco``; building a MujocoPlant does."""

from __future__ import annotations

from typing import Any

from .kinematic import KINDS, PLANTS, KinematicPlant
from .mujoco import MISSING, MujocoPlant, import_mujoco, mujoco_xml
from .params import MujocoParams


def make_plant(scenario: Any):
    """The plant of a scenario (its ``plant``, ``dt``, ``x0``, ``obstacles`` and, for
    "mujoco", ``mujoco``), reset to x0. ConfigError("plant", …) when MuJoCo is missing."""
    if scenario.plant == "mujoco":
        return MujocoPlant(scenario.mujoco, scenario.dt, scenario.obstacles, scenario.x0)
    return KinematicPlant(scenario.plant, scenario.dt, scenario.x0)


__all__ = ["KINDS", "MISSING", "PLANTS", "KinematicPlant", "MujocoParams", "import_mujoco", "MujocoPlant", "make_plant", "mujoco_xml"]
