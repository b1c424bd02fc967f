"""The oriented box: a wall, a crate, a doorway's post."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, ClassVar

import numpy as np

from .. import validation as check
from .shape import Shape, center_check, normal_cdf, point_segment_distance, point_segment_gap

SMOOTH = 2e-3           # m: the box clearance's smoothing (at most about 2·SMOOTH below the distance)


def _size(field: str, value: Any) -> tuple[float, float]:
    return check.vector(field, value, 2, lambda f, v: check.length(f, v))  # type: ignore[return-value]


def _angle(field: str, value: Any) -> float:
    return check.number(field, value, -4 * math.pi, 4 * math.pi, what="an angle in rad, within ±4π")


def _soft_plus(a: Any, sqrt: Callable) -> Any:
    """A smooth max(a, 0) never above it: ½(a + √(a² + s²)) − ½s, s = SMOOTH."""
    return 0.5 * (a + sqrt(a * a + SMOOTH * SMOOTH)) - 0.5 * SMOOTH


@dataclass(frozen=True)
class Box(Shape):
    """A rectangle of ``size`` (length, width) m about ``center`` (m), turned by ``angle``
    rad (counter-clockwise): a wall, a crate, a doorway's post."""

    kind: ClassVar[str] = "box"
    checks: ClassVar[dict[str, Callable[[str, Any], Any]]] = {"center": center_check, "size": _size, "angle": _angle}
    required: ClassVar[tuple[str, ...] | None] = ("center", "size")
    center: tuple[float, float] = (0.0, 0.0)
    size: tuple[float, float] = (1.0, 0.2)
    angle: float = 0.0

    def _local(self, px: Any, py: Any) -> tuple[Any, Any]:
        c, s = math.cos(self.angle), math.sin(self.angle)
        dx, dy = px - self.center[0], py - self.center[1]
        return c * dx + s * dy, -s * dx + c * dy

    def distance(self, p: np.ndarray, grow: float = 0.0) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        lx, ly = self._local(p[..., 0], p[..., 1])
        qx, qy = np.abs(lx) - 0.5 * self.size[0], np.abs(ly) - 0.5 * self.size[1]
        outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
        return outside + np.minimum(np.maximum(qx, qy), 0.0) - grow

    def clearance(self, px: Any, py: Any, grow: float, margin: Any, sqrt: Callable = np.sqrt,
                  squared: bool = False) -> Any:
        """‖(s(|l_x| − h_x), s(|l_y| − h_y))‖ − grow − margin, s a smooth max(·, 0) from below
        (about 2 mm under the distance outside; about 0 inside, where nothing may be)."""
        lx, ly = self._local(px, py)
        hx, hy = 0.5 * self.size[0], 0.5 * self.size[1]
        sx = _soft_plus(lx - hx, sqrt) + _soft_plus(-lx - hx, sqrt)
        sy = _soft_plus(ly - hy, sqrt) + _soft_plus(-ly - hy, sqrt)
        return sqrt(sx * sx + sy * sy + SMOOTH * SMOOTH) - SMOOTH - grow - margin

    def segment_distance(self, a: np.ndarray, b: np.ndarray, grow: float = 0.0) -> np.ndarray:
        """Exactly: the least of the distance at the segment's ends, where it crosses the
        lines that bound the distance's linear pieces (the sides' lines, the axes, the
        diagonals), and from each corner to the segment."""
        a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
        (ax, ay), (bx, by) = self._local(a[..., 0], a[..., 1]), self._local(b[..., 0], b[..., 1])
        dx, dy = bx - ax, by - ay
        hx, hy = 0.5 * self.size[0], 0.5 * self.size[1]
        taus = [np.zeros_like(ax), np.ones_like(ax)]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):   # a tiny delta: τ clipped to 0 or 1
            for start, delta, levels in ((ax, dx, (-hx, 0.0, hx)), (ay, dy, (-hy, 0.0, hy)),
                                         (ax - ay, dx - dy, (hx - hy, hy - hx)), (ax + ay, dx + dy, (hx - hy, hy - hx))):
                taus += [np.clip(np.where(delta != 0, (level - start) / delta, 0.0), 0.0, 1.0) for level in levels]
        local = np.stack([np.stack([ax + t * dx, ay + t * dy], axis=-1) for t in taus])
        qx, qy = np.abs(local[..., 0]) - hx, np.abs(local[..., 1]) - hy
        d = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0)) + np.minimum(np.maximum(qx, qy), 0.0)
        corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        to_corner = point_segment_distance(np.stack([ax, ay], -1), np.stack([bx, by], -1), corners)
        return np.minimum(d.min(axis=0), to_corner.min(axis=-1)) - grow

    def segment_meets(self, a: tuple[float, float], b: tuple[float, float], grow: float = 0.0) -> bool:
        """In plain Python: the segment meets the rectangle grown by ``grow`` along either
        axis (Liang–Barsky), or passes within ``grow`` of a corner."""
        (ax, ay), (bx, by) = self._local(a[0], a[1]), self._local(b[0], b[1])
        hx, hy = 0.5 * self.size[0], 0.5 * self.size[1]
        if _clips(ax, ay, bx, by, hx + grow, hy) or _clips(ax, ay, bx, by, hx, hy + grow):
            return True
        return any(point_segment_gap(cx, cy, (ax, ay), (bx, by)) < grow
                   for cx, cy in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)))

    def step_dip(self, step: float, grow: float = 0.0) -> float:
        """:meth:`Shape.step_dip`: past a right-angled corner rounded by ``grow``, exactly
        (grow + step/2)·cos 45° − grow (the step tangent to the corner's arc, square to its
        diagonal), where step/2 > grow and the sides run at least (step/2 − grow)·cos 45° from
        the corner; else the bound of a point grown by ``grow``."""
        half = 0.5 * step
        if half <= grow or (half - grow) * math.sqrt(0.5) > min(self.size):
            return super().step_dip(step, grow)
        return (grow + half) * math.sqrt(0.5) - grow

    def outline(self) -> np.ndarray:
        hx, hy = 0.5 * self.size[0], 0.5 * self.size[1]
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        c, s = math.cos(self.angle), math.sin(self.angle)
        return local @ np.array([[c, s], [-s, c]]) + np.asarray(self.center)

    def anchor(self, toward: np.ndarray | None) -> np.ndarray:
        """The point of the midline along the longer side nearest ``toward`` (None: the centre)."""
        c = np.array(self.center, dtype=float)
        if toward is None:
            return c
        long = 0 if self.size[0] >= self.size[1] else 1
        half = 0.5 * abs(self.size[0] - self.size[1])
        axis = np.array([math.cos(self.angle), math.sin(self.angle)])
        if long == 1:
            axis = np.array([-axis[1], axis[0]])
        return c + float(np.clip((np.asarray(toward, dtype=float) - c) @ axis, -half, half)) * axis

    def hit_probability(self, mean: np.ndarray, sigma: float, grow: float = 0.0) -> np.ndarray:
        """P(q in the rectangle grown by ``grow`` on every side), which holds the grown box."""
        mean = np.asarray(mean, dtype=float)
        lx, ly = self._local(mean[..., 0], mean[..., 1])
        out = 1.0
        for l, h in ((lx, 0.5 * self.size[0] + grow), (ly, 0.5 * self.size[1] + grow)):
            out = out * (normal_cdf((h - l) / sigma) - normal_cdf((-h - l) / sigma))
        return out

    def mujoco_asset(self, name: str, height: float) -> str:
        return ""

    def mujoco_geom(self, name: str, height: float, rgba: str) -> str:
        (cx, cy), (lx, ly) = self.center, self.size
        return (f'<geom name="{name}" type="box" size="{lx / 2!r} {ly / 2!r} {height / 2!r}" '
                f'pos="{float(cx)!r} {float(cy)!r} {height / 2!r}" euler="0 0 {float(self.angle)!r}" rgba="{rgba}"/>')


def _clips(ax: float, ay: float, bx: float, by: float, hx: float, hy: float) -> bool:
    """Whether the segment (ax, ay) → (bx, by) meets the open rectangle |x| < hx, |y| < hy."""
    lo, hi = 0.0, 1.0
    for p, q in ((-(bx - ax), ax + hx), (bx - ax, hx - ax), (-(by - ay), ay + hy), (by - ay, hy - ay)):
        if p == 0:
            if q <= 0:
                return False
        elif p < 0:
            lo = max(lo, q / p)
        else:
            hi = min(hi, q / p)
    return lo < hi
