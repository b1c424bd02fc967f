"""Obstacle shapes behind one interface (docs/problem.md §1): a disc, an oriented box and
the workspace's four sides (half-planes), and any convex shape a user registers.

Every distance is the signed distance (m; negative inside) of a point to the shape grown
by ``grow`` m (the robot's radius: a convex shape grown by a disc has the distance less
``grow``). A shape gives its distance for points (NumPy), its least distance along
segments, a symbolic clearance for the NLP (CasADi through ``sqrt``: smooth, and never
above the distance where it matters), its outline (for drawing, bounds and gaps), an upper
bound on the probability that a noisy point or a noisy step meets it, and its MuJoCo geom.
A subclass gives ``kind``, its fields with their ``checks``, :meth:`Shape.distance`,
:meth:`Shape.clearance` and :meth:`Shape.outline`; the rest follows from those, and
:func:`register_shape` makes ``[[obstacles]] kind = "..."`` find it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import validation as check
from ..errors import ConfigError
from .box import Box
from .disc import Disc
from .shape import Shape, point_segment_distance
from .side import Side, sides


def gap(a: Shape, b: Shape, grow: float = 0.0) -> float:
    """Free width (m) between two shapes, each obstacle grown by ``grow`` (a side is not),
    negative where they overlap: exact where one is a disc or a side, else by the outlines'
    points (exact for polygons)."""
    if isinstance(a, Side) or isinstance(b, Side):
        side, other = (a, b) if isinstance(a, Side) else (b, a)
        if isinstance(other, Disc):
            c, r = other.center[side.axis], other.radius + grow
            return c - (side.offset + r) if side.sign > 0 else (side.offset - r) - c
        return float(np.min(side.distance(other.outline()))) - grow
    if isinstance(a, Disc) and isinstance(b, Disc):
        return float(np.linalg.norm(np.subtract(a.center, b.center))) - (a.radius + grow) - (b.radius + grow)
    if isinstance(a, Disc) or isinstance(b, Disc):
        disc, other = (a, b) if isinstance(a, Disc) else (b, a)
        return float(other.distance(np.asarray(disc.center, dtype=float), grow)) - (disc.radius + grow)
    return float(min(np.min(b.distance(a.outline())), np.min(a.distance(b.outline())))) - 2 * grow


SHAPES: dict[str, type[Shape]] = {"disc": Disc, "box": Box}


def register_shape(cls: type[Shape]) -> type[Shape]:
    """Register a Shape subclass under its ``kind`` for ``[[obstacles]]`` tables (usable as a
    class decorator); a kind already taken is refused."""
    if not (isinstance(cls, type) and issubclass(cls, Shape) and cls.kind):
        raise ConfigError("shape", f"must be a Shape subclass with a kind, got {check.shown(cls)}")
    if cls.kind in SHAPES and SHAPES[cls.kind] is not cls:
        raise ConfigError("shape", f"kind {cls.kind!r} is registered already")
    SHAPES[cls.kind] = cls
    return cls


def shape_from_dict(data: Any, where: str) -> Shape:
    """A shape from its table ``where`` (e.g. ``obstacles[0]``): ``kind`` (default "disc")
    and the fields of that kind (those in its ``required``: every one unless it says)."""
    data = dict(check.table(where, data))
    kind = data.pop("kind", "disc")
    if not isinstance(kind, str) or kind not in SHAPES:
        raise ConfigError(f"{where}.kind", f"unknown shape {check.shown(kind)} (choose from {', '.join(SHAPES)})")
    cls = SHAPES[kind]
    names = check.field_names(cls)
    check.known_keys(where, data, names, f"unknown key for shape {check.shown(kind)}")
    required = names if cls.required is None else list(cls.required)
    missing = [n for n in required if n not in data]
    if missing:
        raise ConfigError(where, f"a {kind} needs {', '.join(required)} (missing {', '.join(missing)})")
    try:
        return cls(**data)
    except ConfigError as exc:
        raise ConfigError(exc.field.replace("obstacle", where, 1), exc.problem) from None


__all__ = ["SHAPES", "Box", "Disc", "Shape", "Side", "gap", "point_segment_distance", "register_shape",
           "shape_from_dict", "sides"]
