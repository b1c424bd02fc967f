"""A family of random scenarios, every map drawn well-posed.

:func:`random_scenario` draws one map of a :class:`Family` from a seed: a reference of
one of the family's kinds, obstacles (discs, and boxes with ``box_share``) of which at
least ``near_share`` sit on or within ``near`` m of the reference, a robot radius and a
plant. A draw is kept only where it is well-posed (:func:`rejection`): the start keeps
``check_margin``·√(k + 1) m clear, k the steps the robot turns in place before it faces away
from an obstacle (:func:`~trajtrack.problem.start_margin`), and a point path over a grid of
``check_cell`` m that moves at most v_max·Δ a step keeps ``check_margin`` at every sample and
stays clear between them (:func:`~trajtrack.bound.grid_path`, a geometric check: no
controller runs). Otherwise the same generator draws again, up to ``tries`` times.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Callable, ClassVar

import numpy as np

from . import validation as check
from .bound import MOST_BYTES, Bound, grid_path
from .errors import ConfigError
from .fileio import read_toml
from .plants.spec import PLANTS
from .problem import start_is_clear, start_margin
from .references import MAX_RATIO, Circle, FigureEight, Lissajous, Reference, Waypoints
from .scenario import DT_RANGE, MAX_OBSTACLES, MAX_STEPS, Scenario
from .shapes import Box, Disc, Shape

KINDS = ("circle", "lissajous", "figure_eight", "waypoints")
SPEED_SAMPLES = 2_000     # samples a lap at which a reference's peak speed is read
MOST_TRIES = 10_000
MARGIN_TRIES = 3          # margins the check tries, check_margin to half a step
_REASONS = {"x0": "start", "reference.period": "speed"}   # a refused draw's reason, by the field refused
PLACE_TRIES = 20          # placements of an obstacle before one that covers the start is kept
NOISE_SIGMAS = 3.0        # the check's clearance in standard deviations of one step's position noise


def _span(low: float, high: float, integer: bool = False) -> Callable[[str, Any], tuple]:
    """The check of a range [lo, hi] with low <= lo <= hi <= high."""
    def each(field: str, value: Any) -> float:
        return check.integer(field, value, int(low), int(high)) if integer else check.number(field, value, low, high)

    def span(field: str, value: Any) -> tuple:
        lo, hi = check.vector(field, value, 2, each)
        if hi < lo:
            raise ConfigError(field, f"must be [low, high] with low <= high, got [{lo:g}, {hi:g}]")
        return lo, hi
    return span


def _choices(allowed: tuple, integer: bool = False) -> Callable[[str, Any], tuple]:
    """The check of a non-empty list of distinct choices among ``allowed`` (or integers 1..MAX_RATIO)."""
    def choices(field: str, value: Any) -> tuple:
        items = check.sequence(field, value, 1, 100, "choices")
        out = tuple(check.integer(f"{field}[{i}]", v, 1, MAX_RATIO) if integer else
                    check.one_of(f"{field}[{i}]", v, allowed) for i, v in enumerate(items))
        if len(set(out)) != len(out):
            raise ConfigError(field, f"must not repeat a choice, got {check.shown(list(out))}")
        return out
    return choices


def _share(field: str, value: Any) -> float:
    return check.number(field, value, 0.0, 1.0, what="a share in [0, 1]")


@dataclass(frozen=True)
class Family:
    """The parameters of the scenario family (m, s), each overridable and checked here."""

    checks: ClassVar[dict[str, Callable[[str, Any], Any]]] = {
        "kinds": _choices(KINDS), "ratios": _choices((), integer=True),
        "period": _span(DT_RANGE[0], 1e5), "size": _span(1e-3, check.MOST_LENGTH),
        "waypoints": _span(3, 100, integer=True), "obstacles": _span(0, MAX_OBSTACLES, integer=True),
        "radius": _span(1e-3, check.MOST_LENGTH), "near_share": _share, "near": check.non_negative,
        "box_share": _share, "box_aspect": _span(1.0, 100.0), "robot_radius": _span(0.0, check.MOST_LENGTH),
        "plants": _choices(tuple(PLANTS)), "dt": partial(check.number, low=DT_RANGE[0], high=DT_RANGE[1]),
        "steps": partial(check.integer, least=1, most=MAX_STEPS), "half_width": check.length,
        "speed_share": partial(check.number, low=0.0, high=1.0, low_open=True, what="a share in (0, 1]"),
        "check_margin": check.non_negative, "check_cell": check.length, "most_error": check.non_negative,
        "tries": partial(check.integer, least=1, most=MOST_TRIES)}

    kinds: tuple[str, ...] = KINDS
    """Reference kinds, drawn with equal chance (circle, lissajous, figure_eight, waypoints)."""
    ratios: tuple[int, ...] = (1, 2, 3)
    """Lissajous frequency ratios, equal chance; δ = π/2 for an odd one, 0 for an even one."""
    period: tuple[float, float] = (30.0, 60.0)
    """s: the reference's period, a multiple of ``dt`` drawn uniformly, at least what keeps
    its peak speed at ``speed_share`` · v_max."""
    size: tuple[float, float] = (1.2, 2.4)
    """m: the circle's radius, each half-axis A, B of the Lissajous and figure-eight curves,
    each waypoint's distance from the middle; below ``half_width``."""
    waypoints: tuple[int, int] = (4, 8)
    """How many waypoints a waypoints reference has (about evenly spaced in angle)."""
    obstacles: tuple[int, int] = (2, 6)
    """How many obstacles a map has."""
    radius: tuple[float, float] = (0.2, 0.6)
    """m: a disc's radius, half a box's shorter side."""
    near_share: float = 0.5
    """The least share of the obstacles (rounded up) placed on or within ``near`` of the reference."""
    near: float = 0.3
    """m: the largest gap between such an obstacle and a point of the reference."""
    box_share: float = 0.25
    """The chance that an obstacle is a box (at a uniform angle), not a disc."""
    box_aspect: tuple[float, float] = (1.0, 2.5)
    """A box's longer side over its shorter one."""
    robot_radius: tuple[float, float] = (0.0, 0.3)
    """m: the robot's body radius."""
    plants: tuple[str, ...] = ("euler", "exact")
    """Plants, drawn with equal chance."""
    dt: float = 0.5
    """s: the control step."""
    steps: int = 240
    """Control steps of a run."""
    half_width: float = 3.0
    """m: the workspace is [−half_width, half_width]², the references about its middle."""
    speed_share: float = 0.9
    """The reference's peak speed (sampled at SPEED_SAMPLES points a lap) over v_max, at most."""
    check_margin: float = NOISE_SIGMAS * max(Scenario.sigma[:2])
    """m: the clearance the check's path keeps; the start keeps it times √(k + 1), k the steps the
    robot turns in place before it faces away from an obstacle
    (:func:`~trajtrack.problem.start_margin`); default 3 σ of one step's position noise (0.12 m):
    one step's noise carries a point that far toward an obstacle about once in 740 steps."""
    check_cell: float = 0.05
    """m: the cell of the check's grid."""
    most_error: float = 0.5
    """m: the check's path may keep a mean distance to the reference of at most this (a
    map that no path follows closer is rejected as "far")."""
    tries: int = 100
    """Draws from one seed before giving up (ConfigError naming ``tries``)."""

    def __post_init__(self) -> None:
        for name, fn in self.checks.items():
            check.set_fields(self, **{name: fn(name, getattr(self, name))})
        lo, hi = (math.ceil(self.period[0] / self.dt - 1e-9), math.floor(self.period[1] / self.dt + 1e-9))
        if hi < max(lo, 2):
            raise ConfigError("period", f"must hold a multiple (>= 2) of dt = {self.dt:g} s, got "
                                        f"[{self.period[0]:g}, {self.period[1]:g}] s")
        for name, value in (("size", self.size[1]), ("robot_radius", 2 * self.robot_radius[1])):
            if value >= self.half_width:
                raise ConfigError(name, f"must stay below half_width ({self.half_width:g} m), got {value:g} m")
        need = 8.0 * self.steps * (math.ceil(2 * self.half_width / self.check_cell) + 1) ** 2
        if need > MOST_BYTES:
            raise ConfigError("check_cell", f"gives the check a grid over {self.steps:,} steps that needs "
                                            f"{need / 2**30:,.2f} GiB, more than {MOST_BYTES / 2**30:g} GiB")

    def replace(self, **changes: Any) -> "Family":
        """A copy with some fields changed (checked; an unknown one is refused by name)."""
        check.known_keys("", changes, check.field_names(Family))
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Family":
        """A family file: each key a field, over the defaults."""
        return check.from_table(cls, read_toml(path), "", cls())


@dataclass(frozen=True)
class Draw:
    """One map drawn: the ``scenario``, the ``rejected`` draws before it and their
    ``reasons`` (start, reference, speed, path, segment, far), and ``witness``, the check's path."""

    scenario: Scenario
    rejected: int
    reasons: tuple[str, ...]
    witness: Bound


def random_scenario(seed: int, family: Family | None = None, **overrides: Any) -> Scenario:
    """The well-posed map of ``seed`` in ``family`` (default: Family()) with ``overrides``
    of its fields; deterministic in the seed."""
    return draw(seed, (family or Family()).replace(**overrides)).scenario


def draw(seed: int, family: Family | None = None) -> Draw:
    """The map of ``seed`` with its rejected draws (numpy default_rng(seed), drawn again
    until :func:`rejection` passes one); ConfigError naming ``tries`` if none does."""
    family = check.instance("family", family or Family(), Family)
    rng = np.random.default_rng(check.integer("seed", seed, 0, check.MOST_SEED))
    reasons: list[str] = []
    for _ in range(family.tries):
        try:
            scenario = _scenario(rng, family)
        except ConfigError as exc:        # e.g. a reference leaving the workspace
            reasons.append(_REASONS.get(exc.field, exc.field.split("[")[0]))
            continue
        reason, witness = rejection(scenario, family)
        if reason is None:
            return Draw(scenario, len(reasons), tuple(reasons), witness)
        reasons.append(reason)
    counts = ", ".join(f"{reasons.count(r)} {r}" for r in sorted(set(reasons)))
    raise ConfigError("tries", f"no well-posed map in {family.tries} draws from seed {seed} (rejected: {counts})")


def rejection(scenario: Scenario, family: Family) -> tuple[str | None, Bound | None]:
    """Why ``scenario`` is not well-posed ("start", "path", "segment" or "far"; None where
    it is), and the check's path where one was found. Where the best path at ``check_margin``
    cuts an obstacle between samples, paths at larger margins are tried, up to half a
    step's reach (at which no step between clear samples meets a convex obstacle)."""
    if not start_is_clear(scenario, family.check_margin):
        return "start", None
    widest = max(family.check_margin, 0.5 * max(abs(scenario.v_min), abs(scenario.v_max)) * scenario.dt)
    witness = None
    for margin in np.unique(np.linspace(family.check_margin, widest, MARGIN_TRIES)):
        witness = grid_path(scenario, float(margin), family.check_cell)
        if not witness.feasible:
            return ("path" if margin == family.check_margin else "segment"), witness
        if witness.clearance >= 0:
            return (None if witness.per_step <= family.most_error else "far"), witness
    return "segment", witness


def _scenario(rng: np.random.Generator, family: Family) -> Scenario:
    """One draw (not yet checked): ConfigError where the scenario itself refuses it."""
    reference = _timed(rng, family, _shape(rng, family))
    table = reference.states(np.arange(round(reference.period / family.dt)) * family.dt)
    robot = float(rng.uniform(*family.robot_radius))
    plant = family.plants[int(rng.integers(len(family.plants)))]
    obstacles = _obstacles(rng, family, table, robot)
    w = family.half_width
    return Scenario(dt=family.dt, steps=family.steps, x0=tuple(float(v) for v in table[0]), workspace=(-w, w, -w, w),
                    obstacles=obstacles, reference=reference, robot_radius=robot, plant=plant)


def _shape(rng: np.random.Generator, family: Family) -> Reference:
    """A reference of a drawn kind and size, at a period of 1 s."""
    kind = family.kinds[int(rng.integers(len(family.kinds)))]
    size = lambda n=None: rng.uniform(*family.size, n)  # noqa: E731
    if kind == "circle":
        return Circle(period=1.0, radius=float(size()))
    if kind == "lissajous":
        ratio = int(family.ratios[int(rng.integers(len(family.ratios)))])
        return Lissajous(period=1.0, A=float(size()), B=float(size()), ratio=ratio,
                         delta=math.pi / 2 if ratio % 2 else 0.0)
    if kind == "figure_eight":
        return FigureEight(period=1.0, A=float(size()), B=float(size()))
    n = int(rng.integers(family.waypoints[0], family.waypoints[1] + 1))
    angles = 2 * math.pi * (np.arange(n) + rng.uniform(-0.3, 0.3, n)) / n
    radii = size(n)
    return Waypoints(period=1.0, points=tuple(zip(radii * np.cos(angles), radii * np.sin(angles))))


def _timed(rng: np.random.Generator, family: Family, shape: Reference) -> Reference:
    """``shape`` at a drawn period (a multiple of dt, slow enough) and phase (a multiple of dt)."""
    t = np.arange(SPEED_SAMPLES) / SPEED_SAMPLES
    fastest = float(np.max(np.linalg.norm(shape.velocity(t), axis=1)))   # m/s at a period of 1 s
    least = max(family.period[0], fastest / (family.speed_share * Scenario.v_max))
    lo, hi = math.ceil(least / family.dt - 1e-9), math.floor(family.period[1] / family.dt + 1e-9)
    if hi < lo:
        raise ConfigError("reference.period", f"needs at least {least:.3g} s to keep the reference slow enough")
    k = int(rng.integers(lo, hi + 1))
    return dataclasses.replace(shape, period=k * family.dt, phase=int(rng.integers(k)) * family.dt)


def _obstacles(rng: np.random.Generator, family: Family, table: np.ndarray, robot: float) -> tuple[Shape, ...]:
    """The obstacles: the first ⌈near_share·n⌉ near the reference (:func:`_obstacle`), the
    rest anywhere; each placed again (up to PLACE_TRIES times) while it covers the start
    (table[0], the robot's body and :func:`~trajtrack.problem.start_margin` about it)."""
    n = int(rng.integers(family.obstacles[0], family.obstacles[1] + 1))
    near = math.ceil(family.near_share * n - 1e-9)
    out: list[Shape] = []
    for i in range(n):
        for _ in range(PLACE_TRIES):
            shape = _obstacle(rng, family, table, i < near)
            if shape.distance(table[0, :2], robot) >= start_margin(shape, table[0], robot, family.check_margin,
                                                                    family.dt):
                break
        out.append(shape)
    return tuple(out)


def _obstacle(rng: np.random.Generator, family: Family, table: np.ndarray, near: bool) -> Shape:
    """A disc, or with ``box_share`` a box, of drawn inner radius ρ (the disc's radius, half
    the box's shorter side); ``near``: about a drawn reference point, offset along its normal
    by at most ρ + ``near`` (so within ``near`` of it), else anywhere in the workspace."""
    rho = float(rng.uniform(*family.radius))
    box = bool(rng.random() < family.box_share)
    if near:
        x, y, alpha = table[int(rng.integers(len(table)))]
        offset = rng.uniform(-1.0, 1.0) * (rho + family.near)
        center = (float(x - offset * math.sin(alpha)), float(y + offset * math.cos(alpha)))
    else:
        center = tuple(float(v) for v in rng.uniform(-family.half_width, family.half_width, 2))
    if not box:
        return Disc(center, rho)
    aspect = float(rng.uniform(*family.box_aspect))
    return Box(center, (2 * rho * aspect, 2 * rho), float(rng.uniform(0.0, math.pi)))
