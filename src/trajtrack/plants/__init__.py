"""Plants: what a command does to the robot. Kinematic unicycles (Euler, exact) and a
MuJoCo differential-drive robot, all with ``reset(x0)`` and ``step(u, w=None) -> pose``,
registered by name (:mod:`~trajtrack.plants.spec`; :func:`register_plant` adds one).
Importing this package does not import ``mujoco``; building a MujocoPlant does."""

from __future__ import annotations

from typing import Any

from .kinematic import KINDS, KinematicPlant
from .mujoco import MujocoPlant, import_mujoco, mujoco_xml
from .params import MujocoParams
from .spec import MISSING, PLANTS, PlantSpec, register_plant


def make_plant(scenario: Any):
    """The plant of a scenario (its registered :class:`PlantSpec`), reset to x0;
    ConfigError("plant", …) when a module it needs (MuJoCo) is missing."""
    return PLANTS[scenario.plant].make(scenario)


__all__ = ["KINDS", "MISSING", "PLANTS", "KinematicPlant", "MujocoParams", "MujocoPlant", "PlantSpec", "import_mujoco",
           "make_plant", "mujoco_xml", "register_plant"]
