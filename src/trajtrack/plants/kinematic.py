"""The kinematic plants (forward-Euler and exact unicycle) behind the same interface as
:class:`~trajtrack.plants.mujoco.MujocoPlant`: ``reset(x0)`` and ``step(u, w) -> pose``."""

from __future__ import annotations

from typing import Any, Iterable

import numpy as np

from .. import validation as check
from ..dynamics import MODELS, step

KINDS = tuple(MODELS)


class KinematicPlant:
    """The unicycle stepped by :func:`~trajtrack.dynamics.step` with model ``kind``
    ("euler" or "exact") over ``dt`` s, plus additive noise."""

    def __init__(self, kind: str = "euler", dt: float = 0.5, x0: Iterable[float] = (0.0, 0.0, 0.0)) -> None:
        self.kind = check.one_of("plant", kind, KINDS)
        self.dt = float(dt)
        self.reset(x0)

    def reset(self, x0: Iterable[float]) -> np.ndarray:
        """Start at x0 (kept as given: the first step wraps θ, as the simulator always did)."""
        self.x = np.asarray(x0, dtype=float).reshape(3).copy()
        return self.pose

    @property
    def pose(self) -> np.ndarray:
        return self.x.copy()

    def step(self, u: Iterable[float], w: Iterable[float] | None = None) -> np.ndarray:
        self.x = step(self.x, np.asarray(u, dtype=float).reshape(2), self.dt,
                      None if w is None else np.asarray(w, dtype=float), self.kind)
        return self.pose


def kinematic_plant(scenario: Any) -> KinematicPlant:
    """The kinematic plant of ``scenario``: its plant's model, ``dt`` and ``x0``."""
    return KinematicPlant(scenario.model, scenario.dt, scenario.x0)
