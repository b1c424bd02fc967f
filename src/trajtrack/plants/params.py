"""The MuJoCo robot's model parameters (the ``[plant.mujoco]`` table of a scenario),
validated through :mod:`trajtrack.validation`. Kept apart from the plant so that a
scenario holds them without importing MuJoCo or the plant."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import validation as check
from ..errors import ConfigError

PREFIX = "plant.mujoco"
# Where each field makes a robot MuJoCo can step at its timestep (low, high; SI units):
# outside, contacts explode or one control step takes minutes.
RANGES: dict[str, tuple[float, float]] = {
    "chassis_mass": (0.1, 1000.0), "chassis_size": (0.01, 10.0), "wheel_radius": (0.005, 5.0),
    "wheel_width": (0.001, 5.0), "track_width": (0.01, 10.0), "wheel_mass": (0.001, 1000.0),
    "friction": (0.01, 10.0), "caster_radius": (0.001, 5.0), "caster_friction": (0.0001, 10.0),
    "kv": (1e-4, 1e4), "torque_limit": (1e-3, 1e5), "wheel_speed_limit": (0.01, 1e4), "timestep": (1e-5, 0.02),
}
MAX_SUBSTEPS = 10_000        # physics steps per control step dt


def _f(name: str) -> str:
    """The field's name as a scenario file spells it."""
    return f"{PREFIX}.{name}"


def _in_range(name: str, field: str, value: Any) -> float:
    """``value`` of field ``name`` within its RANGES."""
    low, high = RANGES[name]
    return check.number(field, value, low, high)


@dataclass(frozen=True)
class MujocoParams:
    """The robot's model, SI units; validated at construction (ConfigError naming
    ``plant.mujoco.<field>``; each field within its RANGES). Defaults: a Pioneer 3-DX–sized
    robot, whose 1.2 m/s top speed covers the scenarios' v ≤ 1 m/s, ω ≤ 1 rad/s. Each
    field's unit and default are in its own docstring below."""

    chassis_mass: float = 9.0
    """kg: the box's mass (P3-DX: 9 kg)."""
    chassis_size: tuple[float, float, float] = (0.38, 0.30, 0.15)
    """m: box length, width, height, centred at axle height."""
    axle_offset: float = 0.06
    """m: how far the axle lies ahead of the box centre, so the centre of mass lies between
    axle and caster and the robot does not rock onto its nose when it brakes."""
    wheel_radius: float = 0.0975
    """m: P3-DX 195 mm wheels."""
    wheel_width: float = 0.05
    """m."""
    track_width: float = 0.33
    """m: distance between wheel mid-planes (P3-DX wheel separation, so ω = (ω_r − ω_l)·
    wheel_radius / track_width)."""
    wheel_mass: float = 0.5
    """kg, each wheel."""
    friction: float = 1.0
    """Wheel–floor sliding friction (rubber on a hard floor, 0.8–1.0)."""
    caster_radius: float = 0.04
    """m: the rear caster, a sphere."""
    caster_friction: float = 0.01
    """The caster's sliding friction: a swivel caster rolls in every direction; a sphere
    with low friction stands in for it."""
    kv: float = 2.0
    """N·m·s/rad: the velocity actuators' gain, torque = kv·(ω_set − ω), a speed loop with a
    time constant of ≈ 30 ms on this robot (≪ Δ)."""
    torque_limit: float = 2.0
    """N·m per wheel: ≈ 41 N of traction, ≈ 4 m/s² on 10 kg, under the grip limit (≈ 4 N·m
    per wheel at μ = 1) and the tipping limit."""
    wheel_speed_limit: float = 12.5
    """rad/s: 1.22 m/s at the rim, the P3-DX's top speed (the command (1, 1) needs 11.9 rad/s
    on the outer wheel)."""
    timestep: float = 0.005
    """s: the physics step, in [1e-5, 0.02]; it must divide the scenario's Δ into at most 10,000
    steps (100 steps per Δ = 0.5 s). Poses differ from those at 1 ms by < 1 mm a step, at
    2.5× less wall time than 2 ms."""

    def __post_init__(self) -> None:
        size = check.vector(_f("chassis_size"), self.chassis_size, 3, lambda f, v: _in_range("chassis_size", f, v))
        check.set_fields(self, chassis_size=size, axle_offset=check.finite(_f("axle_offset"), self.axle_offset),
                         **{n: _in_range(n, _f(n), getattr(self, n)) for n in check.field_names(type(self))
                            if n not in ("chassis_size", "axle_offset")})
        length, _width, height = self.chassis_size
        if self.track_width <= self.wheel_width:
            raise ConfigError(_f("track_width"), f"must exceed wheel_width ({self.wheel_width:g} m), "
                                                 f"got {self.track_width:g}")
        if height / 2 >= self.wheel_radius:
            raise ConfigError(_f("chassis_size"), f"height {height:g} m must be below 2·wheel_radius "
                              f"({2 * self.wheel_radius:g} m) so that the box clears the floor")
        if self.caster_radius > self.wheel_radius:
            raise ConfigError(_f("caster_radius"), f"must not exceed wheel_radius ({self.wheel_radius:g} m), "
                                                   f"got {self.caster_radius:g}")
        if not 0 <= self.axle_offset < length / 2 - self.caster_radius:
            raise ConfigError(_f("axle_offset"), "must lie in [0, chassis length/2 − caster_radius) "
                              f"= [0, {length / 2 - self.caster_radius:g}) m, got {self.axle_offset:g}")
        if self.caster_friction > self.friction:
            raise ConfigError(_f("caster_friction"), f"must not exceed friction ({self.friction:g}), "
                                                     f"got {self.caster_friction:g}")

    def check(self, scenario: Any) -> None:
        """ConfigError naming ``plant.mujoco.timestep`` unless the physics step divides the
        scenario's dt (s) into at most MAX_SUBSTEPS steps."""
        dt, h = scenario.dt, self.timestep
        n = dt / h
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise ConfigError(_f("timestep"), f"must divide dt = {dt:g} s, got {h:g} s")
        if round(n) > MAX_SUBSTEPS:
            raise ConfigError(_f("timestep"), f"must be at least dt / {MAX_SUBSTEPS:,} = {dt / MAX_SUBSTEPS:g} s "
                                              f"(at most {MAX_SUBSTEPS:,} physics steps a control step), got {h:g} s")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "MujocoParams":
        """Defaults overridden by the keys of a ``[plant.mujoco]`` TOML table."""
        return check.from_table(cls, data, PREFIX)

    def to_dict(self) -> dict[str, Any]:
        """The ``[plant.mujoco]`` TOML form (``from_dict`` reads it back)."""
        return {n: list(getattr(self, n)) if n == "chassis_size" else getattr(self, n)
                for n in check.field_names(type(self))}

    @property
    def footprint_radius(self) -> float:
        """Radius (m) of the smallest circle about the axle midpoint that holds the robot's
        outline seen from above (chassis corners, wheel rims): 0.29 m by default. A scenario
        whose robot_radius is below it lets the body touch a disc the geometry calls clear."""
        length, width, _ = self.chassis_size
        rear, front = self.axle_offset + length / 2, length / 2 - self.axle_offset
        wheel = (self.wheel_radius, self.track_width / 2 + self.wheel_width / 2)
        return max(math.hypot(rear, width / 2), math.hypot(front, width / 2), math.hypot(*wheel))

    def wheel_speeds(self, u: np.ndarray) -> np.ndarray:
        """Wheel-speed set points (ω_l, ω_r) in rad/s for commands u = (v, ω) (..., 2)."""
        u = np.asarray(u, dtype=float)
        half = 0.5 * self.track_width * u[..., 1]
        return np.stack([u[..., 0] - half, u[..., 0] + half], axis=-1) / self.wheel_radius


