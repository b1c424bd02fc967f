"""Periodic reference trajectories.

A reference is a closed curve traversed once per ``period`` seconds. It gives the
position r(t) in m and the velocity ṙ(t) in m/s; the reference heading is
α(t) = atan2(ṙ_y, ṙ_x). Every reference takes a ``phase`` (s): it is sampled as
r(t) = r_base(t + phase), so a start anywhere along the lap can be written. The scenario samples it at t = k·Δ into a table of
``period / Δ`` rows, and step k reads row ``k mod n``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Callable, ClassVar

import numpy as np

from . import validation as check
from .errors import ConfigError


MOST_TIME = 1e9      # s: a reference's period or phase
MAX_RATIO = 1_000    # a Lissajous curve's frequency ratio
MAX_POINTS = 10_000  # waypoints of a curve


def _pair(field: str, value: Any) -> tuple[float, float]:
    """A point [x, y] in m."""
    return check.vector(field, value, 2, check.coordinate)  # type: ignore[return-value]


def _points(field: str, value: Any) -> tuple[tuple[float, float], ...]:
    """3 to MAX_POINTS points [x, y] in m."""
    if isinstance(value, np.ndarray) and value.ndim and len(value) <= MAX_POINTS:
        value = list(value)
    points = check.sequence(field, value, 3, MAX_POINTS, "[x, y] points")
    return tuple(_pair(f"{field}[{i}]", p) for i, p in enumerate(points))  # type: ignore[misc]


def _period(field: str, value: Any) -> float:
    return check.number(field, value, 0.0, MOST_TIME, low_open=True, what=f"a time in (0, {MOST_TIME:g}] s")


def _phase(field: str, value: Any) -> float:
    return check.number(field, value, -MOST_TIME, MOST_TIME, what=f"a time in [-{MOST_TIME:g}, {MOST_TIME:g}] s")


def _ratio(field: str, value: Any) -> int:
    return check.integer(field, value, 1, MAX_RATIO)


@dataclass(frozen=True)
class Reference:
    """Base class: subclasses give ``position`` and ``velocity`` of the base curve for
    times t (s); :meth:`states` samples them at t + ``phase`` (s)."""

    kind: ClassVar[str] = ""
    # the check of each field: a function (field name, value) -> canonical value
    checks: ClassVar[dict[str, Callable[[str, Any], Any]]] = {"period": _period, "phase": _phase}
    period: float = 50.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        for name, fn in self.checks.items():
            object.__setattr__(self, name, fn(f"reference.{name}", getattr(self, name)))

    def position(self, t: np.ndarray) -> np.ndarray:
        """Positions (len(t), 2) in m at times t (s)."""
        raise NotImplementedError

    def velocity(self, t: np.ndarray) -> np.ndarray:
        """Velocities (len(t), 2) in m/s at times t (s)."""
        raise NotImplementedError

    def states(self, t: np.ndarray) -> np.ndarray:
        """Reference states (len(t), 3) at times t (s), i.e. of the base curve at t + phase:
        x, y in m and heading α in rad, α ∈ [−π, π)."""
        t = np.asarray(t, dtype=float) + self.phase
        p = self.position(t)
        v = self.velocity(t)
        alpha = np.arctan2(v[:, 1], v[:, 0])
        alpha = np.where(alpha >= math.pi, alpha - 2 * math.pi, alpha)
        return np.column_stack([p, alpha])

    def to_dict(self) -> dict[str, Any]:
        """The TOML form of this reference (``kind`` plus its fields)."""
        out: dict[str, Any] = {"kind": self.kind}
        for f in fields(self):
            if not f.init:
                continue
            value = getattr(self, f.name)
            out[f.name] = [list(v) for v in value] if f.name == "points" else (
                list(value) if isinstance(value, tuple) else value)
        return out


@dataclass(frozen=True)
class Lissajous(Reference):
    """r(t) = (A sin(a t + δ), B sin(b t)) with a = 2π/period and b = ratio·a (docs/problem.md §1)."""

    kind: ClassVar[str] = "lissajous"
    checks = {**Reference.checks, "A": check.coordinate, "B": check.coordinate, "ratio": _ratio,
              "delta": check.angle}
    A: float = 2.0
    B: float = 2.0
    ratio: int = 3
    delta: float = math.pi / 2

    def _freqs(self) -> tuple[float, float]:
        a = 2 * math.pi / self.period
        return a, self.ratio * a

    def position(self, t: np.ndarray) -> np.ndarray:
        a, b = self._freqs()
        return np.column_stack([self.A * np.sin(a * t + self.delta), self.B * np.sin(b * t)])

    def velocity(self, t: np.ndarray) -> np.ndarray:
        a, b = self._freqs()
        return np.column_stack([self.A * a * np.cos(a * t + self.delta), self.B * b * np.cos(b * t)])


@dataclass(frozen=True)
class Circle(Reference):
    """A circle of ``radius`` m about ``center``, counter-clockwise, starting at angle 0."""

    kind: ClassVar[str] = "circle"
    checks = {**Reference.checks, "radius": check.length, "center": _pair}
    radius: float = 1.5
    center: tuple[float, float] = (0.0, 0.0)

    def position(self, t: np.ndarray) -> np.ndarray:
        w = 2 * math.pi / self.period
        return np.column_stack([self.center[0] + self.radius * np.cos(w * t),
                                self.center[1] + self.radius * np.sin(w * t)])

    def velocity(self, t: np.ndarray) -> np.ndarray:
        w = 2 * math.pi / self.period
        return np.column_stack([-self.radius * w * np.sin(w * t), self.radius * w * np.cos(w * t)])


@dataclass(frozen=True)
class FigureEight(Reference):
    """Gerono lemniscate r(t) = (A sin(w t), B sin(2 w t)/2), w = 2π/period."""

    kind: ClassVar[str] = "figure_eight"
    checks = {**Reference.checks, "A": check.coordinate, "B": check.coordinate}
    A: float = 2.0
    B: float = 2.0

    def position(self, t: np.ndarray) -> np.ndarray:
        w = 2 * math.pi / self.period
        return np.column_stack([self.A * np.sin(w * t), 0.5 * self.B * np.sin(2 * w * t)])

    def velocity(self, t: np.ndarray) -> np.ndarray:
        w = 2 * math.pi / self.period
        return np.column_stack([self.A * w * np.cos(w * t), self.B * w * np.cos(2 * w * t)])


@dataclass(frozen=True)
class Line(Reference):
    """A shuttle along the segment ``start``–``end`` and back: r(t) = m + d·sin(w t),
    with m the midpoint and d half the segment. The heading is the direction of travel
    and turns by π at each end, where the speed is zero."""

    kind: ClassVar[str] = "line"
    checks = {**Reference.checks, "start": _pair, "end": _pair}
    start: tuple[float, float] = (-2.0, -1.0)
    end: tuple[float, float] = (2.0, 1.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.start == self.end:
            raise ConfigError("reference.end", "must differ from reference.start")

    def _md(self) -> tuple[np.ndarray, np.ndarray]:
        s, e = np.asarray(self.start, float), np.asarray(self.end, float)
        return (s + e) / 2, (e - s) / 2

    def position(self, t: np.ndarray) -> np.ndarray:
        m, d = self._md()
        return m + np.sin(2 * math.pi * t / self.period)[:, None] * d

    def velocity(self, t: np.ndarray) -> np.ndarray:
        m, d = self._md()
        w = 2 * math.pi / self.period
        return (w * np.cos(w * t))[:, None] * d


@dataclass(frozen=True)
class Waypoints(Reference):
    """A closed curve through ``points`` (a periodic cubic spline, parameterised by
    chord length and traversed at constant parameter speed)."""

    kind: ClassVar[str] = "waypoints"
    checks = {**Reference.checks, "points": _points}
    points: tuple[tuple[float, float], ...] = ((2.0, 0.0), (0.0, 2.0), (-2.0, 0.0), (0.0, -2.0))
    _spline: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        pts = np.asarray(self.points, dtype=float)
        closed = np.vstack([pts, pts[:1]])
        chord = np.linalg.norm(np.diff(closed, axis=0), axis=1)
        if np.any(chord <= 0):
            raise ConfigError("reference.points", "consecutive points must differ")
        from scipy.interpolate import CubicSpline

        s = np.concatenate([[0.0], np.cumsum(chord)]) / chord.sum()
        if not np.all(np.diff(s) > 0):              # a segment lost to rounding beside the whole
            raise ConfigError("reference.points", "every segment must be a non-negligible part of the curve's "
                                                  f"length (the points span {np.ptp(pts):.3g} m)")
        object.__setattr__(self, "_spline", CubicSpline(s, closed, bc_type="periodic"))

    def position(self, t: np.ndarray) -> np.ndarray:
        return self._spline((np.asarray(t) / self.period) % 1.0)

    def velocity(self, t: np.ndarray) -> np.ndarray:
        return self._spline((np.asarray(t) / self.period) % 1.0, 1) / self.period


REFERENCES: dict[str, type[Reference]] = {
    cls.kind: cls for cls in (Lissajous, Circle, FigureEight, Line, Waypoints)
}


def reference_from_dict(data: dict[str, Any]) -> Reference:
    """Build a reference from its TOML table: ``kind`` plus the fields of that kind."""
    data = dict(data)
    kind = data.pop("kind", "lissajous")
    if not isinstance(kind, str) or kind not in REFERENCES:
        raise ConfigError("reference.kind", f"unknown reference {check.shown(kind)} (choose from "
                                            f"{', '.join(REFERENCES)})")
    cls = REFERENCES[kind]
    check.known_keys("reference", data, check.field_names(cls), f"unknown key for reference {check.shown(kind)}")
    return cls(**data)
