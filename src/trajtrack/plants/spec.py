"""The registered plants: a name (a scenario's ``plant``) -> :class:`PlantSpec`, the
kinematic model controllers plan with and how the plant is built for a scenario.

Built in: "euler" and "exact" (the kinematic unicycles) and "mujoco" (a differential-drive
robot in MuJoCo, planned with the exact unicycle). :func:`register_plant` adds one.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Callable

from .. import validation as check
from ..dynamics import MODELS
from ..errors import ConfigError
from .kinematic import kinematic_plant
from .mujoco import MISSING, mujoco_plant


@dataclass(frozen=True)
class PlantSpec:
    """A plant: its ``model`` ("euler" or "exact", the kinematic model controllers plan
    with), ``build`` (a function scenario -> plant with ``reset(x0)`` and ``step(u, w) ->
    pose``, or "module:function" imported on first use) and ``requires`` (a module it
    needs, with the line that says how to install it)."""

    model: str
    build: str | Callable[[Any], Any]
    requires: tuple[str, str] | None = None

    def __post_init__(self) -> None:
        check.one_of("model", self.model, tuple(MODELS))
        if not (callable(self.build) or (isinstance(self.build, str) and ":" in self.build)):
            raise ConfigError("build", f"must be a function or 'module:function', got {check.shown(self.build)}")

    def require(self) -> None:
        """ConfigError naming ``plant`` when the module it needs cannot be imported."""
        if self.requires is not None:
            try:
                importlib.import_module(self.requires[0])
            except ImportError:
                raise ConfigError("plant", self.requires[1]) from None

    def make(self, scenario: Any) -> Any:
        """The plant of ``scenario``, reset to its start."""
        self.require()
        build = self.build
        if isinstance(build, str):
            module, _, name = build.partition(":")
            build = getattr(importlib.import_module(module), name)
        return build(scenario)


PLANTS: dict[str, PlantSpec] = {
    "euler": PlantSpec("euler", kinematic_plant),
    "exact": PlantSpec("exact", kinematic_plant),
    "mujoco": PlantSpec("exact", mujoco_plant, ("mujoco", MISSING)),
}


def register_plant(name: str, spec: PlantSpec, replace: bool = False) -> None:
    """Register ``spec`` as the plant ``name`` (what ``[plant] kind`` and ``--plant`` name);
    a name taken is refused unless ``replace``."""
    check.plain_name("name", name)
    check.instance("spec", spec, PlantSpec, "a trajtrack.plants.PlantSpec")
    if name in PLANTS and not replace:
        raise ConfigError("name", f"plant {name!r} is registered already (give replace=True to replace it)")
    PLANTS[name] = spec
