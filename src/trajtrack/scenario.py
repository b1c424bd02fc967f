"""The tracking problem: time step, start, controls, noise, workspace, obstacles,
reference and cost weights (SPEC §1). Frozen and validated at construction."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError
from .references import Lissajous, Reference, reference_from_dict

HEADING_COSTS = ("1-cos", "(1-cos)^2")


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(name, f"must be a finite number, got {value!r}")
    return float(value)


def _vector(name: str, value: Any, n: int) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != n:
        raise ConfigError(name, f"must be a list of {n} numbers, got {value!r}")
    return tuple(_finite(f"{name}[{i}]", v) for i, v in enumerate(value))


@dataclass(frozen=True)
class Obstacle:
    """A disc of ``radius`` m about ``center`` (m)."""

    center: tuple[float, float]
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vector("obstacle.center", self.center, 2))
        r = _finite("obstacle.radius", self.radius)
        if r <= 0:
            raise ConfigError("obstacle.radius", f"must be positive, got {r}")
        object.__setattr__(self, "radius", r)


@dataclass(frozen=True)
class Weights:
    """Stage cost p̃ᵀ diag(Q) p̃ + q·h(θ̃) + uᵀ diag(R) u, discount γ.

    ``heading_cost`` is "1-cos" (h = 1 − cos θ̃, SPEC) or "(1-cos)^2" (the seed's form).
    """

    Q: tuple[float, float] = (4.0, 4.0)
    q: float = 2.0
    R: tuple[float, float] = (0.1, 0.1)
    gamma: float = 0.95
    heading_cost: str = "1-cos"

    def __post_init__(self) -> None:
        object.__setattr__(self, "Q", _vector("weights.Q", self.Q, 2))
        object.__setattr__(self, "R", _vector("weights.R", self.R, 2))
        for name in ("Q", "R"):
            if min(getattr(self, name)) < 0:
                raise ConfigError(f"weights.{name}", "entries must be non-negative")
        if _finite("weights.q", self.q) < 0:
            raise ConfigError("weights.q", "must be non-negative")
        g = _finite("weights.gamma", self.gamma)
        if not 0 < g < 1:
            raise ConfigError("weights.gamma", f"must lie in (0, 1), got {g}")
        if self.heading_cost not in HEADING_COSTS:
            raise ConfigError("weights.heading_cost", f"must be one of {', '.join(HEADING_COSTS)}, got {self.heading_cost!r}")

    def to_dict(self) -> dict[str, Any]:
        """The TOML form of these weights."""
        return {"Q": list(self.Q), "q": self.q, "R": list(self.R), "gamma": self.gamma,
                "heading_cost": self.heading_cost}


@dataclass(frozen=True)
class Scenario:
    """The whole problem. Units: m, rad, s; controls v in m/s and ω in rad/s.

    ``workspace`` is (x_min, x_max, y_min, y_max); ``sigma`` the noise standard
    deviations of (x, y, θ) per step; ``steps`` the number of control steps.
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
    obstacles: tuple[Obstacle, ...] = (Obstacle((-2.0, -2.0), 0.5), Obstacle((1.0, 2.0), 0.5))
    reference: Reference = field(default_factory=Lissajous)
    weights: Weights = field(default_factory=Weights)

    def __post_init__(self) -> None:
        dt = _finite("dt", self.dt)
        if dt <= 0:
            raise ConfigError("dt", f"must be positive, got {dt}")
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 1:
            raise ConfigError("steps", f"must be a positive integer, got {self.steps!r}")
        object.__setattr__(self, "x0", _vector("x0", self.x0, 3))
        for name in ("v_min", "v_max", "omega_min", "omega_max"):
            object.__setattr__(self, name, _finite(f"controls.{name}", getattr(self, name)))
        if self.v_max < self.v_min:
            raise ConfigError("controls.v_max", f"must be >= controls.v_min ({self.v_min}), got {self.v_max}")
        if self.omega_max < self.omega_min:
            raise ConfigError("controls.omega_max", f"must be >= controls.omega_min ({self.omega_min}), got {self.omega_max}")
        sigma = _vector("sigma", self.sigma, 3)
        if min(sigma) < 0:
            raise ConfigError("sigma", f"must be non-negative, got {list(sigma)}")
        object.__setattr__(self, "sigma", sigma)
        ws = _vector("workspace", self.workspace, 4)
        if not (ws[0] < ws[1] and ws[2] < ws[3]):
            raise ConfigError("workspace", "must satisfy x_min < x_max and y_min < y_max")
        object.__setattr__(self, "workspace", ws)
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if not isinstance(self.reference, Reference):
            raise ConfigError("reference", "must be a Reference")
        n = self.reference.period / dt
        if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 2:
            raise ConfigError("reference.period", f"must be a multiple (>= 2) of dt = {dt} s, got {self.reference.period} s")
        x, y = self.x0[0], self.x0[1]
        if not (ws[0] <= x <= ws[1] and ws[2] <= y <= ws[3]):
            raise ConfigError("x0", f"start ({x}, {y}) lies outside the workspace")
        for i, ob in enumerate(self.obstacles):
            if math.hypot(x - ob.center[0], y - ob.center[1]) <= ob.radius:
                raise ConfigError("x0", f"start ({x}, {y}) lies inside obstacles[{i}] (centre {ob.center}, radius {ob.radius})")

    # ---------------------------------------------------------------- derived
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
    def u_min(self) -> np.ndarray:
        return np.array([self.v_min, self.omega_min])

    @property
    def u_max(self) -> np.ndarray:
        return np.array([self.v_max, self.omega_max])

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # ---------------------------------------------------------------- files
    @classmethod
    def default(cls) -> "Scenario":
        """The default scenario of SPEC §1."""
        return cls()

    @classmethod
    def from_dict(cls, data: dict[str, Any], base: "Scenario | None" = None) -> "Scenario":
        """Override ``base`` (default: SPEC §1) with the keys of a TOML-shaped dict."""
        base = base or cls.default()
        data = dict(data)
        changes: dict[str, Any] = {}
        for key in ("dt", "steps", "x0", "sigma"):
            if key in data:
                changes[key] = data.pop(key)
        if "controls" in data:
            controls = as_table("controls", data.pop("controls"))
            for key, value in controls.items():
                if key not in ("v_min", "v_max", "omega_min", "omega_max"):
                    raise ConfigError(f"controls.{key}", "unknown key (allowed: v_min, v_max, omega_min, omega_max)")
                changes[key] = _finite(f"controls.{key}", value)
        if "workspace" in data:
            wsd = as_table("workspace", data.pop("workspace"))
            ws = list(base.workspace)
            for key, value in wsd.items():
                if key not in ("x", "y"):
                    raise ConfigError(f"workspace.{key}", "unknown key (allowed: x, y)")
                lo, hi = _vector(f"workspace.{key}", value, 2)
                ws[0 if key == "x" else 2: 2 if key == "x" else 4] = [lo, hi]
            changes["workspace"] = tuple(ws)
        if "obstacles" in data:
            raw = data.pop("obstacles")
            if not isinstance(raw, list):
                raise ConfigError("obstacles", "must be an array of tables ([[obstacles]])")
            obstacles = []
            for i, ob in enumerate(raw):
                ob = as_table(f"obstacles[{i}]", ob)
                unknown = set(ob) - {"center", "radius"}
                if unknown:
                    raise ConfigError(f"obstacles[{i}].{sorted(unknown)[0]}", "unknown key (allowed: center, radius)")
                if "center" not in ob or "radius" not in ob:
                    raise ConfigError(f"obstacles[{i}]", "needs both center and radius")
                try:
                    obstacles.append(Obstacle(ob["center"], ob["radius"]))
                except ConfigError as exc:
                    raise ConfigError(exc.field.replace("obstacle", f"obstacles[{i}]", 1), exc.problem) from None
            changes["obstacles"] = tuple(obstacles)
        if "reference" in data:
            changes["reference"] = reference_from_dict(as_table("reference", data.pop("reference")))
        if "weights" in data:
            wd = as_table("weights", data.pop("weights"))
            allowed = {f.name for f in fields(Weights)}
            for key in wd:
                if key not in allowed:
                    raise ConfigError(f"weights.{key}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
            changes["weights"] = dataclasses.replace(base.weights, **wd)
        if data:
            key = sorted(data)[0]
            raise ConfigError(key, "unknown key (allowed: dt, steps, x0, sigma, controls, workspace, obstacles, reference, weights)")
        return dataclasses.replace(base, **changes)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Scenario":
        """Read a scenario file; every key overrides the default scenario."""
        return cls.from_dict(read_toml(path))

    def to_dict(self) -> dict[str, Any]:
        """The TOML-shaped form of this scenario (``from_dict`` reads it back)."""
        return {
            "dt": self.dt, "steps": self.steps, "x0": list(self.x0), "sigma": list(self.sigma),
            "controls": {"v_min": self.v_min, "v_max": self.v_max,
                         "omega_min": self.omega_min, "omega_max": self.omega_max},
            "workspace": {"x": list(self.workspace[:2]), "y": list(self.workspace[2:])},
            "obstacles": [{"center": list(o.center), "radius": o.radius} for o in self.obstacles],
            "reference": self.reference.to_dict(),
            "weights": self.weights.to_dict(),
        }

    def to_toml(self) -> str:
        """This scenario as TOML text."""
        return dumps_toml(self.to_dict())


def as_table(name: str, value: Any) -> dict[str, Any]:
    """``value`` if it is a TOML table (dict), else ConfigError naming ``name``."""
    if not isinstance(value, dict):
        raise ConfigError(name, "must be a table")
    return value


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; a missing or malformed file raises ConfigError naming it."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(path), "no such file")
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), f"malformed TOML: {exc}") from None


def dumps_toml(data: dict[str, Any]) -> str:
    """Write a dict of scalars, lists, tables and arrays of tables as TOML."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v) if isinstance(v, int) else repr(float(v))
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        raise TypeError(f"cannot write {type(v).__name__} as TOML")

    def table(prefix: str, d: dict[str, Any], lines: list[str]) -> None:
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict) and not _is_table_array(v)}
        for k, v in scalars.items():
            lines.append(f"{k} = {value(v)}")
        for k, v in d.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                lines.append(f"\n[{name}]")
                table(name, v, lines)
            elif _is_table_array(v):
                for item in v:
                    lines.append(f"\n[[{name}]]")
                    table(name, item, lines)

    lines: list[str] = []
    table("", data, lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and len(v) > 0 and all(isinstance(x, dict) for x in v)
