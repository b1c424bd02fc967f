"""The disc, the obstacle of docs/problem.md §1, with its exact distances and bounds."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, ClassVar

import numpy as np

from .. import validation as check
from .shape import Shape, center_check, normal_cdf, point_segment_distance, point_segment_gap


@dataclass(frozen=True)
class Disc(Shape):
    """A disc of ``radius`` m about ``center`` (m)."""

    kind: ClassVar[str] = "disc"
    checks: ClassVar[dict[str, Callable[[str, Any], Any]]] = {"center": center_check, "radius": check.length}
    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.5

    @property
    def corner_radius(self) -> float:  # type: ignore[override]
        return self.radius

    def distance(self, p: np.ndarray, grow: float = 0.0) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return np.hypot(p[..., 0] - self.center[0], p[..., 1] - self.center[1]) - (self.radius + grow)

    def clearance(self, px: Any, py: Any, grow: float, margin: Any, sqrt: Callable = np.sqrt,
                  squared: bool = False) -> Any:
        """‖p − c‖ − (r + grow + margin), or with ``squared`` ‖p − c‖² − (r + grow + margin)²."""
        d2 = (px - self.center[0]) ** 2 + (py - self.center[1]) ** 2
        r = (self.radius + grow) + margin
        return d2 - r ** 2 if squared else sqrt(d2) - r

    def outline(self, n: int = 64) -> np.ndarray:
        t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        return np.column_stack([self.center[0] + self.radius * np.cos(t), self.center[1] + self.radius * np.sin(t)])

    def bounds(self, grow: float = 0.0) -> tuple[float, float, float, float]:
        (cx, cy), r = self.center, self.radius + grow
        return cx - r, cx + r, cy - r, cy + r

    def meets(self, box: tuple[float, float, float, float]) -> bool:
        """Whether the disc meets the rectangle ``box``: its centre is nearer than r."""
        (cx, cy), (x0, x1, y0, y1) = self.center, box
        return math.hypot(cx - min(max(cx, x0), x1), cy - min(max(cy, y0), y1)) < self.radius

    def anchor(self, toward: np.ndarray | None) -> np.ndarray:
        """The centre."""
        return np.array(self.center, dtype=float)

    def describe(self) -> str:
        return f"the disc at ({self.center[0]:g}, {self.center[1]:g}) of radius {self.radius:g}"

    def segment_distance(self, a: np.ndarray, b: np.ndarray, grow: float = 0.0) -> np.ndarray:
        return point_segment_distance(a, b, np.array([self.center]))[..., 0] - (self.radius + grow)

    def segment_meets(self, a: tuple[float, float], b: tuple[float, float], grow: float = 0.0) -> bool:
        """In plain Python (:func:`~trajtrack.shapes.shape.point_segment_gap`)."""
        return point_segment_gap(self.center[0], self.center[1], a, b) < self.radius + grow

    def hit_probability(self, mean: np.ndarray, sigma: float, grow: float = 0.0) -> np.ndarray:
        """P(q in the grown disc), exactly (a non-central χ² with 2 degrees of freedom)."""
        from scipy.stats import ncx2

        d = np.hypot(mean[..., 0] - self.center[0], mean[..., 1] - self.center[1])
        return ncx2.cdf(((self.radius + grow) / sigma) ** 2, 2, (d / sigma) ** 2)

    def step_risk(self, p: np.ndarray, q_mean: np.ndarray, sigma: float, grow: float = 0.0) -> np.ndarray:
        """The disc is met iff q lies in it or in its shadow, the cone of its tangents from p
        beyond the chord of their tangent points; each bounded by one half-plane (exact Φ)."""
        p, q = np.asarray(p, dtype=float), np.asarray(q_mean, dtype=float)
        radius = self.radius + grow
        d = np.asarray(self.center) - p
        d0 = max(float(np.linalg.norm(d, axis=-1)), 1e-12)       # p at the centre: inside, 1 below
        if d0 <= radius:
            return np.ones(q.shape[:-1])
        u = d / d0
        m = q - p
        mu, mn = np.sum(m * u, axis=-1), m[..., 1] * u[0] - m[..., 0] * u[1]
        sin_a, cos_a = radius / d0, math.sqrt(max(d0 ** 2 - radius ** 2, 0.0)) / d0
        shadow = np.minimum.reduce([mu * sin_a - mn * cos_a, mu * sin_a + mn * cos_a, mu - d0 * cos_a ** 2])
        disc = radius - np.linalg.norm(q - np.asarray(self.center), axis=-1)
        return normal_cdf(shadow / sigma) + normal_cdf(disc / sigma)

    def mujoco_asset(self, name: str, height: float) -> str:
        return ""

    def mujoco_geom(self, name: str, height: float, rgba: str) -> str:
        (cx, cy), r = self.center, self.radius
        return (f'<geom name="{name}" type="cylinder" size="{float(r)!r} {height / 2!r}" '
                f'pos="{float(cx)!r} {float(cy)!r} {height / 2!r}" rgba="{rgba}"/>')

    def to_dict(self) -> dict[str, Any]:
        """``center`` and ``radius`` (a disc is the default kind)."""
        return {"center": list(self.center), "radius": self.radius}
