"""The GPI grids: error state (t, p̃x, p̃y, θ̃) and controls (v, ω).

t runs over the reference's period (``scenario.period_steps`` nodes, not part of the
grid object); p̃x, p̃y over [−extent, extent] m, uniform or "quadratic" (x = extent·s|s|
for uniform s ∈ [−1, 1], denser near zero error); θ̃ over the circle, ``ntheta`` nodes
−π + 2πk/ntheta (no node at both −π and π); controls on a uniform (nv × nomega) grid
over U. The online one-step lookahead searches a finer (lookahead_nv × lookahead_nomega) set.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ... import validation as check
from ...errors import MOST_FIELD, ConfigError, one_line
from ...fileio import read_toml
from ...scenario import Scenario

SPACINGS = ("uniform", "quadratic")
MAX_NODES = 100_000   # nodes along any one axis of a grid (the product is checked against memory)


@dataclass(frozen=True)
class Grid:
    """Node counts and layout of the GPI grids (validated at construction)."""

    nx: int = 21
    ny: int = 21
    ntheta: int = 40
    nv: int = 6
    nomega: int = 11
    extent: float = 3.0
    spacing: str = "quadratic"
    lookahead_nv: int = 11
    lookahead_nomega: int = 21

    def __post_init__(self) -> None:
        check.set_fields(self, **{name: check.integer(f"grid.{name}", getattr(self, name), least, MAX_NODES)
                                  for name, least in (("nx", 3), ("ny", 3), ("ntheta", 3), ("nv", 1), ("nomega", 1),
                                                      ("lookahead_nv", 1), ("lookahead_nomega", 1))})
        check.set_fields(self, extent=check.length("grid.extent", self.extent),
                         spacing=check.one_of("grid.spacing", self.spacing, SPACINGS))

    # ------------------------------------------------------------------ nodes
    def position_nodes(self, n: int) -> np.ndarray:
        """n increasing position nodes (m) on [−extent, extent], symmetric about 0."""
        s = np.linspace(-1.0, 1.0, n)
        return self.extent * (s * np.abs(s) if self.spacing == "quadratic" else s)

    @property
    def x_nodes(self) -> np.ndarray:
        """p̃x nodes (nx,) in m."""
        return self.position_nodes(self.nx)

    @property
    def y_nodes(self) -> np.ndarray:
        """p̃y nodes (ny,) in m."""
        return self.position_nodes(self.ny)

    @property
    def theta_nodes(self) -> np.ndarray:
        """θ̃ nodes (ntheta,) in rad: −π + 2πk/ntheta."""
        return -math.pi + 2 * math.pi * np.arange(self.ntheta) / self.ntheta

    @staticmethod
    def _span(lo: float, hi: float, n: int) -> np.ndarray:
        return np.full(1, 0.5 * (lo + hi)) if n == 1 else np.linspace(lo, hi, n)

    def controls(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
        """Control nodes v (nv,) in m/s and ω (nomega,) in rad/s on U."""
        return (self._span(scenario.v_min, scenario.v_max, self.nv),
                self._span(scenario.omega_min, scenario.omega_max, self.nomega))

    def lookahead_controls(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
        """The online lookahead's finer control nodes v (lookahead_nv,), ω (lookahead_nomega,)."""
        return (self._span(scenario.v_min, scenario.v_max, self.lookahead_nv),
                self._span(scenario.omega_min, scenario.omega_max, self.lookahead_nomega))

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """The TOML form of this grid (``from_dict`` reads it back)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Grid":
        """A grid from a dict of its fields (unknown keys raise ConfigError)."""
        return check.from_table(cls, data, "grid")

    @classmethod
    def from_toml(cls, path: str | Path) -> "Grid":
        """Read a grid file: its keys at top level, or under a [grid] table and nothing beside it."""
        data = read_toml(path)
        if "grid" not in data:
            return cls.from_dict(data)
        check.known_keys("", data, ("grid",), "unknown key beside the [grid] table")
        return cls.from_dict(data["grid"])

    @classmethod
    def preset(cls, name: str) -> "Grid":
        """``default`` (docs/problem.md §4: 21 × 21 × 40, controls 6 × 11) or ``fine`` (41 × 41 × 64, 11 × 21)."""
        if name not in PRESETS:
            raise ConfigError("grid", f"unknown grid preset {check.shown(name)} (choose from {', '.join(PRESETS)}, "
                                      "a Grid, a grid table or a .toml path)")
        return PRESETS[name]


def nearest_index(nodes: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Index of the node of increasing ``nodes`` nearest to each x (ties: the lower node)."""
    right = np.clip(np.searchsorted(nodes, x), 1, len(nodes) - 1)
    return np.where(np.abs(nodes[right - 1] - x) <= np.abs(nodes[right] - x), right - 1, right)


PRESETS: dict[str, Grid] = {
    "default": Grid(),
    "fine": Grid(nx=41, ny=41, ntheta=64, nv=11, nomega=21, lookahead_nv=21, lookahead_nomega=41),
}


def resolve_grid(grid: "Grid | str | Path | dict") -> Grid:
    """A Grid from a Grid, a preset name, a path to a TOML grid file, or a grid table
    (a dict of Grid fields, e.g. an inline table of a sweep file). A file's errors name the
    field ``grid`` and, in the message, the file and its key."""
    if isinstance(grid, Grid):
        return grid
    if isinstance(grid, dict):
        return Grid.from_dict(grid)
    if isinstance(grid, Path) or (isinstance(grid, str) and grid.endswith(".toml")):
        try:
            return Grid.from_toml(grid)
        except ConfigError as exc:
            where = "" if exc.field == one_line(str(grid), MOST_FIELD) else f"{exc.field}: "  # the file's own
            raise ConfigError("grid", f"{check.shown(str(grid))}: {where}{exc.problem}") from None
    if isinstance(grid, str):
        return Grid.preset(grid)
    raise ConfigError("grid", f"must be 'default', 'fine', a Grid, a .toml path or a grid table, "
                              f"got {check.shown(grid)}")
