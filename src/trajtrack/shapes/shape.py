"""The shape interface: what every obstacle shape gives (see :mod:`trajtrack.shapes`),
and the defaults that follow from a shape's distance and outline."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Callable, ClassVar

import numpy as np

from .. import validation as check

GOLDEN_STEPS = 60       # golden-section steps along a segment: 0.618^60 ≈ 3e-13 of its length


def normal_cdf(x: Any) -> Any:
    from scipy.special import ndtr

    return ndtr(x)


@dataclass(frozen=True)
class Shape:
    """Base class of the obstacle shapes (convex); see the module docstring."""

    kind: ClassVar[str] = ""
    checks: ClassVar[dict[str, Callable[[str, Any], Any]]] = {}
    required: ClassVar[tuple[str, ...] | None] = None
    """The fields a TOML table must give (None: every field)."""
    corner_radius: ClassVar[float] = 0.0
    """The least radius of curvature of the outline (m): 0 at a corner."""

    def __post_init__(self) -> None:
        for name, fn in self.checks.items():
            object.__setattr__(self, name, fn(f"obstacle.{name}", getattr(self, name)))

    def distance(self, p: np.ndarray, grow: float = 0.0) -> np.ndarray:
        """Signed distance (m) of points p (..., 2) to the shape grown by ``grow`` -> (...)."""
        raise NotImplementedError

    def clearance(self, px: Any, py: Any, grow: float, margin: Any, sqrt: Callable = np.sqrt,
                  squared: bool = False) -> Any:
        """A smooth clearance of (px, py) (symbolic with ``sqrt=casadi.sqrt``), at most the
        distance to the grown shape less ``margin`` wherever that is positive (``squared``:
        a disc's form in m², others ignore it)."""
        raise NotImplementedError

    def outline(self) -> np.ndarray:
        """Points (n, 2) of the outline, counter-clockwise (a polygon's vertices)."""
        raise NotImplementedError

    def bounds(self, grow: float = 0.0) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the grown shape, m."""
        pts = self.outline()
        (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
        return float(x0 - grow), float(x1 + grow), float(y0 - grow), float(y1 + grow)

    def meets(self, box: tuple[float, float, float, float]) -> bool:
        """Whether the shape may meet the rectangle ``box`` (x_min, x_max, y_min, y_max):
        its bounds do."""
        x0, x1, y0, y1 = self.bounds()
        return x0 < box[1] and x1 > box[0] and y0 < box[3] and y1 > box[2]

    def anchor(self, toward: np.ndarray | None) -> np.ndarray:
        """A point inside the shape, (2,), on the side of ``toward`` (None: its middle): the
        end of a barrier segment through a gap it closes (here its outline's centroid)."""
        return self.outline().mean(axis=0)

    def describe(self) -> str:
        """The shape in words, for messages."""
        return f"the {self.kind} " + ", ".join(f"{f.name} {_plain(getattr(self, f.name))}" for f in fields(self))

    def segment_distance(self, a: np.ndarray, b: np.ndarray, grow: float = 0.0) -> np.ndarray:
        """Least signed distance (m) along each segment a → b (..., 2) -> (...): a
        golden-section search of the distance, convex along a segment (both of a step's
        points in one call of :meth:`distance`)."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        a, b = np.broadcast_arrays(a, b)

        def f(*taus: np.ndarray) -> np.ndarray:
            return self.distance(a + np.stack(taus)[..., None] * (b - a), grow)

        lo, hi, g = np.zeros(a.shape[:-1]), np.ones(a.shape[:-1]), (math.sqrt(5.0) - 1.0) / 2.0
        for _ in range(GOLDEN_STEPS):
            m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
            d1, d2 = f(m1, m2)
            left = d1 < d2
            hi, lo = np.where(left, m2, hi), np.where(left, lo, m1)
        return np.min(f(np.zeros_like(lo), np.ones_like(lo), 0.5 * (lo + hi)), axis=0)

    def segment_meets(self, a: tuple[float, float], b: tuple[float, float], grow: float = 0.0) -> bool:
        """Whether one segment a → b meets the grown shape (:meth:`segment_distance` < 0)."""
        return bool(self.segment_distance(np.asarray(a, dtype=float), np.asarray(b, dtype=float), grow) < 0)

    def step_dip(self, step: float, grow: float = 0.0) -> float:
        """How far (m) from the shape grown by ``grow`` both ends of a straight step of length
        at most ``step`` (m) can lie while the step touches it, at most: √(R² + step²/4) − R,
        R = corner_radius + grow (each point of the grown outline lies on a disc of radius R
        inside it; exact for a disc)."""
        r = self.corner_radius + grow
        return float(np.sqrt(r ** 2 + step ** 2 / 4) - r)

    def hit_probability(self, mean: np.ndarray, sigma: float, grow: float = 0.0) -> np.ndarray:
        """An upper bound on P(q in the grown shape), q ~ N(mean, σ²I₂), mean (..., 2): the
        half-plane of the nearest point, Φ(−d/σ) (1 inside)."""
        d = self.distance(mean, grow)
        return np.where(d > 0, normal_cdf(-d / sigma), 1.0)

    def nearest_direction(self, p: np.ndarray, grow: float = 0.0) -> np.ndarray:
        """Minus the unit gradient (2,) of the distance at a point p (2,), by forward
        differences of 1e-7 m: from p outside the grown shape toward its nearest point (from
        p inside, away from the nearest point of its outline)."""
        p = np.asarray(p, dtype=float)
        d0 = float(self.distance(p, grow))
        grad = np.array([float(self.distance(p + e, grow)) - d0 for e in np.eye(2) * 1e-7])
        return -grad / max(float(np.linalg.norm(grad)), 1e-12)

    def step_risk(self, p: np.ndarray, q_mean: np.ndarray, sigma: float, grow: float = 0.0) -> np.ndarray:
        """An upper bound on P(the segment p → q meets the grown shape), q ~ N(q_mean, σ²I₂),
        p (2,), q_mean (..., 2) -> (...). Such a q lies beyond the supporting line at the
        shape's point nearest p and within the wedge of its tangents from p (those of the
        outline's points grown by ``grow``: exact for a polygon), so the bound is Φ(least
        depth into those half-planes / σ); p inside: 1."""
        p, m = np.asarray(p, dtype=float), np.asarray(q_mean, dtype=float) - np.asarray(p, dtype=float)
        d0 = float(self.distance(p, grow))
        if d0 <= 0:
            return np.ones(m.shape[:-1])
        u = self.nearest_direction(p, grow)
        depths = [m @ u - d0]
        rel = self.outline() - p
        ccw = np.arctan2(u[0] * rel[:, 1] - u[1] * rel[:, 0], rel @ u)  # each point's angle from u
        spread = np.arcsin(np.clip(grow / np.maximum(np.linalg.norm(rel, axis=1), 1e-12), 0.0, 1.0))
        left, right = float(np.max(ccw + spread)), float(np.max(spread - ccw))
        if max(left, right) < math.pi / 2:                       # a wedge narrower than a half-plane
            for angle, side in ((left, -1.0), (-right, 1.0)):
                c, s = math.cos(angle), math.sin(angle)
                ray = np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])
                depths.append(side * (ray[0] * m[..., 1] - ray[1] * m[..., 0]))
        return normal_cdf(np.minimum.reduce(depths) / sigma)

    def mujoco_geom(self, name: str, height: float, rgba: str) -> str:
        """The MJCF geom of the (not grown) shape as a static prism of ``height`` m (here
        the mesh of :meth:`mujoco_asset`)."""
        return f'<geom name="{name}" type="mesh" mesh="{name}" rgba="{rgba}"/>'

    def mujoco_asset(self, name: str, height: float) -> str:
        """The MJCF asset the geom needs ("" for none): here the outline's prism as a mesh."""
        pts = self.outline()
        vertices = " ".join(f"{float(x)!r} {float(y)!r} {z!r}" for z in (0.0, float(height)) for x, y in pts)
        return f'<mesh name="{name}" vertex="{vertices}"/>'

    def to_dict(self) -> dict[str, Any]:
        """The TOML table of the shape: ``kind`` and its fields."""
        return {"kind": self.kind, **{f.name: _plain(getattr(self, f.name)) for f in fields(self)}}


def _plain(value: Any) -> Any:
    return [_plain(v) for v in value] if isinstance(value, tuple) else value


def center_check(field: str, value: Any) -> tuple[float, float]:
    return check.vector(field, value, 2, check.coordinate)  # type: ignore[return-value]



def point_segment_gap(px: float, py: float, a: tuple[float, float], b: tuple[float, float]) -> float:
    """Distance (m) from the point (px, py) to the segment a → b, in plain Python (a few µs,
    for the checks made every control step)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    dd = dx * dx + dy * dy
    cx, cy = px - a[0], py - a[1]
    tau = min(max((cx * dx + cy * dy) / dd, 0.0), 1.0) if dd > 0 else 0.0
    return math.hypot(cx - tau * dx, cy - tau * dy)


def point_segment_distance(a: np.ndarray, b: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """Distance from each point (n, 2) to each segment a–b (a, b: (..., 2)) -> (..., n): to
    a + τ(b − a), τ the projection of c − a on b − a clipped to [0, 1] (0 for a point)."""
    a = np.asarray(a, dtype=float)[..., None, :]
    d = np.asarray(b, dtype=float)[..., None, :] - a
    c = np.asarray(centers, dtype=float).reshape(-1, 2)
    dd = np.sum(d * d, axis=-1)
    tau = np.clip(np.sum((c - a) * d, axis=-1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(a + tau[..., None] * d - c, axis=-1)
