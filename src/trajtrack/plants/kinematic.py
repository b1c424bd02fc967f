"""The kinematic plants (forward-Euler and exact unicycle) behind the same interface as
:class:`~trajtrack.plants.mujoco.MujocoPlant`: ``reset(x0)`` and ``step(u, w) -> pose``."""

from __future__ import annotations

from typing import Iterable

import numpy as np

from ..dynamics import exact_step, step, wrap
from ..errors import ConfigError

KINDS = ("euler", "exact")


class KinematicPlant:
    """The unicycle stepped by :func:`~trajtrack.dynamics.step` ("euler") or
    :func:`~trajtrack.dynamics.exact_step` ("exact") over ``dt`` s, plus additive noise."""

    def __init__(self, kind: str = "euler", dt: float = 0.5, x0: Iterable[float] = (0.0, 0.0, 0.0)) -> None:
        if kind not in KINDS:
            raise ConfigError("plant", f"must be one of {', '.join(KINDS)} or mujoco, got {kind!r}")
        self.kind = kind
        self.dt = float(dt)
        self._f = step if kind == "euler" else exact_step
        self.reset(x0)

    def reset(self, x0: Iterable[float]) -> np.ndarray:
        x = np.asarray(x0, dtype=float).reshape(3).copy()
        x[2] = wrap(x[2])
        self.x = x
        return self.pose

    @property
    def pose(self) -> np.ndarray:
        return self.x.copy()

    def step(self, u: Iterable[float], w: Iterable[float] | None = None) -> np.ndarray:
        self.x = self._f(self.x, np.asarray(u, dtype=float).reshape(2), self.dt,
                         None if w is None else np.asarray(w, dtype=float))
        return self.pose
