"""The tracking problem: time step, start, controls, noise, workspace, obstacles,
robot radius, reference, cost weights and plant (docs/problem.md §1). Frozen and
validated at construction."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from . import validation as check
from .errors import ConfigError
from .fileio import dumps_toml, read_toml
from .plants.spec import PLANTS
from .references import Lissajous, Reference, reference_from_dict
from .shapes import Disc, Shape, shape_from_dict, sides
from .weights import Weights

CONTROL_KEYS = ("v_min", "v_max", "omega_min", "omega_max")
SCENARIO_KEYS = ("dt", "steps", "x0", "sigma", "controls", "workspace", "obstacles", "robot_radius", "reference",
                 "weights", "plant")
# Limits that keep a run's cost within this machine (README "Bad input"): steps of a run and
# rows of the reference table, each at most a million (minutes of CPU, megabytes of memory).
MAX_STEPS = 1_000_000
MAX_PERIOD_STEPS = 1_000_000
MAX_OBSTACLES = 200          # discs of a scenario (each adds rows to every NLP stage and a GPI mask)
DT_RANGE = (1e-3, 1e3)       # s: the control step
LEAST_WIDTH = 1e-3           # m: the workspace's least width


Obstacle = Disc   # a disc, under the name the obstacles had before they had shapes


@dataclass(frozen=True)
class Scenario:
    """The whole problem. Units: m, rad, s; controls v in m/s and ω in rad/s.

    ``workspace`` is (x_min, x_max, y_min, y_max); ``sigma`` the noise standard
    deviations of (x, y, θ) per step; ``steps`` the number of control steps;
    ``robot_radius`` the robot's body, a disc about its centre (a collision is a centre
    closer than disc radius + robot_radius); ``plant`` what the simulator steps, a
    registered plant (:data:`~trajtrack.plants.PLANTS`): "euler" (the forward-Euler
    unicycle), "exact" (the exact unicycle) or "mujoco" (a MuJoCo differential-drive
    robot), each plus the additive noise; ``plant_params`` that plant's parameters (an
    instance of its spec's ``params`` class, e.g. MujocoParams; None gives its defaults,
    and stays None for a plant without parameters).
    """

    dt: float = 0.5
    steps: int = 240
    x0: tuple[float, float, float] = (1.5, 0.0, math.pi / 2)
    v_min: float = 0.0
    v_max: float = 1.0
    omega_min: float = -1.0
    omega_max: float = 1.0
    sigma: tuple[float, float, float] = (0.04, 0.04, 0.004)
    workspace: tuple[float, float, float, float] = (-3.0, 3.0, -3.0, 3.0)
    obstacles: tuple[Shape, ...] = (Disc((-2.0, -2.0), 0.5), Disc((1.0, 2.0), 0.5))
    reference: Reference = field(default_factory=Lissajous)
    weights: Weights = field(default_factory=Weights)
    robot_radius: float = 0.0
    plant: str = "euler"
    plant_params: Any = None

    def __post_init__(self) -> None:
        dt = check.number("dt", self.dt, *DT_RANGE, what=f"a time step in [{DT_RANGE[0]:g}, {DT_RANGE[1]:g}] s")
        plant = check.one_of("plant.kind", self.plant, tuple(PLANTS))
        check.set_fields(self, plant=plant, plant_params=PLANTS[plant].params_for(plant, self.plant_params))
        check.set_fields(self, dt=dt, steps=check.integer("steps", self.steps, 1, MAX_STEPS),
                         x0=check.vector("x0", self.x0, 3, (check.coordinate, check.coordinate, check.angle)),
                         **{k: check.finite(f"controls.{k}", getattr(self, k)) for k in CONTROL_KEYS})
        ws = check.vector("workspace", self.workspace, 4, check.coordinate)
        if not (ws[1] - ws[0] >= LEAST_WIDTH and ws[3] - ws[2] >= LEAST_WIDTH):
            raise ConfigError("workspace", f"must satisfy x_min < x_max and y_min < y_max, each at least "
                                           f"{LEAST_WIDTH:g} m apart, got x = [{ws[0]:g}, {ws[1]:g}], "
                                           f"y = [{ws[2]:g}, {ws[3]:g}]")
        rr = check.length("robot_radius", self.robot_radius, zero=True)
        if 2 * rr >= min(ws[1] - ws[0], ws[3] - ws[2]):
            raise ConfigError("robot_radius", f"must leave the robot room in the workspace ({ws[1] - ws[0]:g} × "
                                              f"{ws[3] - ws[2]:g} m), got {rr:g} m")
        self._check_controls(ws)
        sigma = check.vector("sigma", self.sigma, 3)
        size = max(ws[1] - ws[0], ws[3] - ws[2])
        for i, (value, high) in enumerate(zip(sigma, (size, size, math.pi))):
            if not 0 <= value <= high:
                raise ConfigError(f"sigma[{i}]", f"must lie in [0, {high:g}] (the workspace's size, or π for "
                                                 f"the heading), got {value:g}")
        obstacles = check.sequence("obstacles", self.obstacles, most=MAX_OBSTACLES, what="shapes")
        check.set_fields(self, robot_radius=rr, sigma=sigma, workspace=ws, obstacles=tuple(
            check.instance(f"obstacles[{i}]", o, Shape, "a trajtrack shape (Disc, Box)")
            for i, o in enumerate(obstacles)))
        check.instance("reference", self.reference, Reference, "a Reference")
        check.instance("weights", self.weights, Weights, "a trajtrack.Weights")
        n = self.reference.period / dt
        if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 2:
            raise ConfigError("reference.period", f"must be a multiple (>= 2) of dt = {dt:g} s, "
                                                  f"got {self.reference.period:g} s")
        if round(n) > MAX_PERIOD_STEPS:
            raise ConfigError("reference.period", f"must be at most {MAX_PERIOD_STEPS:,} steps of dt = {dt:g} s, "
                                                  f"got {self.reference.period:g} s")
        self._check_geometry()
        self._check_start()
        hook = getattr(self.plant_params, "check", None)
        if callable(hook):
            hook(self)

    def _check_controls(self, ws: tuple[float, ...]) -> None:
        """Ordered bounds, and finite in a physical sense: a step at full speed may not cross
        the workspace's diagonal ten times over, nor turn more than half a circle."""
        for lo, hi in (("v_min", "v_max"), ("omega_min", "omega_max")):
            if getattr(self, hi) < getattr(self, lo):
                raise ConfigError(f"controls.{hi}", f"must be >= controls.{lo} ({getattr(self, lo):g}), "
                                                    f"got {getattr(self, hi):g}")
        limits = {"v": 10 * math.hypot(ws[1] - ws[0], ws[3] - ws[2]) / self.dt, "omega": math.pi / self.dt}
        for name in CONTROL_KEYS:
            value, high = getattr(self, name), limits[name.split("_")[0]]
            if abs(value) > high:
                raise ConfigError(f"controls.{name}", f"must lie within ±{high:.3g} (a step of dt = {self.dt:g} s "
                                                      f"may not cross the workspace ten times or turn half a "
                                                      f"circle), got {value:g}")

    def _check_geometry(self) -> None:
        """Every obstacle meets the workspace; the reference stays inside it."""
        x0, x1, y0, y1 = self.workspace
        for i, ob in enumerate(self.obstacles):
            if not ob.meets(self.workspace):
                raise ConfigError(f"obstacles[{i}]", f"{ob.describe()} lies entirely outside the workspace")
        p = self.reference_table[:, :2]
        out = (p[:, 0] < x0) | (p[:, 0] > x1) | (p[:, 1] < y0) | (p[:, 1] > y1)
        if not np.all(np.isfinite(p)):
            raise ConfigError("reference", "gives positions that are not finite numbers")
        if np.any(out):
            k = int(np.argmax(out))
            raise ConfigError("reference", f"leaves the workspace at t = {k * self.dt:g} s "
                                           f"(point ({p[k, 0]:.3g}, {p[k, 1]:.3g}))")

    def _check_start(self) -> None:
        """The start lies in the workspace and outside every disc grown by the robot's radius."""
        (x, y), ws, rr = self.x0[:2], self.workspace, self.robot_radius
        if not (ws[0] <= x <= ws[1] and ws[2] <= y <= ws[3]):
            raise ConfigError("x0", f"start ({x:g}, {y:g}) lies outside the workspace")
        for i, ob in enumerate(self.obstacles):
            if ob.distance(np.array([x, y]), rr) <= 0:
                body = f" grown by robot_radius {rr:g}" if rr else ""
                raise ConfigError("x0", f"start ({x:g}, {y:g}) lies inside obstacles[{i}] ({ob.describe()}){body}")

    # ---------------------------------------------------------------- derived
    @cached_property
    def sides(self) -> tuple[Shape, ...]:
        """The workspace's four sides (x_min, x_max, y_min, y_max) as obstacle shapes."""
        return sides(self.workspace)

    @property
    def period_steps(self) -> int:
        """Steps per period of the reference."""
        return int(round(self.reference.period / self.dt))

    @cached_property
    def reference_table(self) -> np.ndarray:
        """Reference states (period_steps, 3): row k is (r_x, r_y, α) at t = kΔ."""
        table = self.reference.states(np.arange(self.period_steps) * self.dt)
        table.setflags(write=False)
        return table

    def ref(self, k: int | np.ndarray) -> np.ndarray:
        """Reference state(s) at step(s) k (any integer; taken modulo the period)."""
        return self.reference_table[np.asarray(k) % self.period_steps]

    @property
    def model(self) -> str:
        """The kinematic model controllers plan with, as the plant's spec declares it
        ("euler" for the Euler plant; "exact" for the exact and the MuJoCo plants)."""
        return PLANTS[self.plant].model

    @property
    def u_min(self) -> np.ndarray:
        return np.array([self.v_min, self.omega_min])

    @property
    def u_max(self) -> np.ndarray:
        return np.array([self.v_max, self.omega_max])

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with some fields changed (validated again). A new ``plant`` without
        ``plant_params`` takes the new plant's default parameters."""
        new = changes.get("plant", self.plant)
        if "plant_params" not in changes and not (isinstance(new, str) and new == self.plant):
            changes["plant_params"] = None
        return dataclasses.replace(self, **changes)

    # ---------------------------------------------------------------- files
    @classmethod
    def default(cls) -> "Scenario":
        """The default scenario of docs/problem.md §1."""
        return cls()

    @classmethod
    def from_dict(cls, data: dict[str, Any], base: "Scenario | None" = None) -> "Scenario":
        """Override ``base`` (default: docs/problem.md §1) with the keys of a TOML-shaped dict."""
        base = base or cls.default()
        check.known_keys("", check.table("scenario", data), SCENARIO_KEYS)
        changes = {k: data[k] for k in ("dt", "steps", "x0", "sigma", "robot_radius") if k in data}
        controls = check.table("controls", data.get("controls", {}))
        check.known_keys("controls", controls, CONTROL_KEYS)
        changes.update(controls)
        if "workspace" in data:
            wsd = check.table("workspace", data["workspace"])
            check.known_keys("workspace", wsd, ("x", "y"))
            x, y = (check.vector(f"workspace.{k}", wsd.get(k, old), 2, check.coordinate)
                    for k, old in (("x", base.workspace[:2]), ("y", base.workspace[2:])))
            changes["workspace"] = x + y
        if "obstacles" in data:
            obstacles = check.sequence("obstacles", data["obstacles"], most=MAX_OBSTACLES,
                                       what="tables ([[obstacles]])")
            changes["obstacles"] = tuple(shape_from_dict(ob, f"obstacles[{i}]") for i, ob in enumerate(obstacles))
        if "reference" in data:
            changes["reference"] = reference_from_dict(check.table("reference", data["reference"]))
        if "weights" in data:
            changes["weights"] = Weights.from_dict(check.table("weights", data["weights"]), base.weights)
        if "plant" in data:
            changes.update(_plant_from(data["plant"], base))
        return base.replace(**changes)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Scenario":
        """Read a scenario file; every key overrides the default scenario. Its
        ``[controller.NAME]`` option tables are the controllers', not the scenario's: they
        are read (and checked) by :func:`trajtrack.experiments.load_config`."""
        data = read_toml(path)
        data.pop("controller", None)
        return cls.from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        """The TOML-shaped form of this scenario (``from_dict`` reads it back)."""
        return {
            "dt": self.dt, "steps": self.steps, "x0": list(self.x0), "sigma": list(self.sigma),
            "controls": {"v_min": self.v_min, "v_max": self.v_max,
                         "omega_min": self.omega_min, "omega_max": self.omega_max},
            "workspace": {"x": list(self.workspace[:2]), "y": list(self.workspace[2:])},
            "obstacles": [o.to_dict() for o in self.obstacles],
            "reference": self.reference.to_dict(),
            "robot_radius": self.robot_radius,
            "weights": self.weights.to_dict(),
            "plant": self._plant_dict(),
        }

    def _plant_dict(self) -> dict[str, Any]:
        """The ``[plant]`` table: ``kind``, and the ``[plant.<kind>]`` parameters where the
        plant has them."""
        out: dict[str, Any] = {"kind": self.plant}
        if self.plant_params is not None:
            out[self.plant] = self.plant_params.to_dict()
        return out

    def to_toml(self) -> str:
        """This scenario as TOML text."""
        return dumps_toml(self.to_dict())


def _plant_from(raw: Any, base: Scenario) -> dict[str, Any]:
    """Scenario fields from ``plant = "KIND"`` or a ``[plant]`` table: ``kind`` (default
    ``base``'s) and the ``[plant.<kind>]`` table its spec's ``params`` class reads (the
    defaults overridden by its keys)."""
    if isinstance(raw, str):
        return {"plant": raw}
    table = check.table("plant", raw)
    kind = check.one_of("plant.kind", table.get("kind", base.plant), tuple(PLANTS))
    for key in table:
        if key not in ("kind", kind) and key in PLANTS:
            raise ConfigError(f"plant.{check.key_name(key)}", f"is the table of plant {key!r}, but the plant kind "
                                                             f"is {kind!r} (set [plant] kind = {key!r} to use it)")
    out: dict[str, Any] = {"plant": kind}
    if kind in table:
        out["plant_params"] = PLANTS[kind].read_params(kind, table[kind])
    check.known_keys("plant", table, ("kind", kind) if PLANTS[kind].params is not None else ("kind",))
    return out
