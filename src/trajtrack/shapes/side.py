"""The workspace's sides as obstacle shapes (half-planes)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, ClassVar

import numpy as np

from .shape import Shape, normal_cdf


@dataclass(frozen=True)
class Side(Shape):
    """One side of the workspace as an obstacle: everything beyond ``offset`` (m) along
    ``axis`` (0: x, 1: y), below it for ``sign`` +1, above it for −1; its distance is
    sign·(p[axis] − offset), positive inside the workspace."""

    kind: ClassVar[str] = "side"
    axis: int = 0
    sign: float = 1.0
    offset: float = 0.0

    def distance(self, p: np.ndarray, grow: float = 0.0) -> np.ndarray:
        return self.sign * (np.asarray(p, dtype=float)[..., self.axis] - self.offset) - grow

    def clearance(self, px: Any, py: Any, grow: float, margin: Any, sqrt: Callable = np.sqrt,
                  squared: bool = False) -> Any:
        """sign·(p[axis] − offset) − margin (grow is not taken: the test is on the centre)."""
        x = px if self.axis == 0 else py
        d = x - self.offset if self.sign > 0 else self.offset - x
        return d if isinstance(margin, (int, float)) and margin == 0 else d - margin   # no node for a zero margin

    def segment_distance(self, a: np.ndarray, b: np.ndarray, grow: float = 0.0) -> np.ndarray:
        return np.minimum(self.distance(a, grow), self.distance(b, grow))

    def hit_probability(self, mean: np.ndarray, sigma: float, grow: float = 0.0) -> np.ndarray:
        return normal_cdf(-self.distance(mean, grow) / sigma)

    def step_risk(self, p: np.ndarray, q_mean: np.ndarray, sigma: float, grow: float = 0.0) -> np.ndarray:
        """A step leaves the (convex) workspace iff its end does: Φ(−d(q)/σ)."""
        return self.hit_probability(q_mean, sigma, grow)


def sides(workspace: tuple[float, float, float, float]) -> tuple[Side, Side, Side, Side]:
    """The workspace's four sides (x_min, x_max, y_min, y_max) as obstacles, in that order."""
    x0, x1, y0, y1 = workspace
    return Side(0, 1.0, x0), Side(0, -1.0, x1), Side(1, 1.0, y0), Side(1, -1.0, y1)
