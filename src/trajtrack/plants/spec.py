"""The registered plants: a name (a scenario's ``plant``) -> :class:`PlantSpec`, the
kinematic model controllers plan with and how the plant is built for a scenario.

Built in: "euler" and "exact" (the kinematic unicycles) and "mujoco" (a differential-drive
robot in MuJoCo, planned with the exact unicycle, with :class:`MujocoParams`).
:func:`register_plant` adds one, with a parameter dataclass of its own where it has one.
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
from .params import MujocoParams


@dataclass(frozen=True)
class PlantSpec:
    """A plant: its ``model`` ("euler" or "exact", the kinematic model controllers plan
    with), ``build`` (a function scenario -> plant with ``reset(x0)`` and ``step(u, w) ->
    pose``, or "module:function" imported on first use), ``requires`` (a module it
    needs, with the line that says how to install it) and ``params`` (None, or the frozen
    dataclass of its parameters, a scenario's ``plant_params`` and its ``[plant.<kind>]``
    table: a no-argument constructor gives the defaults, ``from_dict(table)`` reads a table
    (ConfigError naming ``plant.<kind>.<field>``), ``to_dict()`` writes one, and an
    optional ``check(scenario)`` checks them against the rest of the scenario)."""

    model: str
    build: str | Callable[[Any], Any]
    requires: tuple[str, str] | None = None
    params: type | None = None

    def __post_init__(self) -> None:
        check.one_of("model", self.model, tuple(MODELS))
        if not (callable(self.build) or (isinstance(self.build, str) and ":" in self.build)):
            raise ConfigError("build", f"must be a function or 'module:function', got {check.shown(self.build)}")
        if self.params is not None and not (isinstance(self.params, type) and all(
                callable(getattr(self.params, m, None)) for m in ("from_dict", "to_dict"))):
            raise ConfigError("params", f"must be None or a class with from_dict and to_dict, "
                                        f"got {check.shown(self.params)}")

    def params_for(self, kind: str, value: Any) -> Any:
        """The parameters of this plant, registered as ``kind``, from ``value``: the defaults
        where None (None for a plant without parameters); ConfigError naming ``plant.<kind>``
        for a value of another type or parameters given to a plant that takes none."""
        field = f"plant.{check.key_name(kind)}"
        if self.params is None:
            if value is not None:
                raise ConfigError(field, f"plant {kind!r} takes no parameters, got {type(value).__name__}")
            return None
        return self.params() if value is None else check.instance(field, value, self.params)

    def read_params(self, kind: str, table: Any) -> Any:
        """The parameters of the ``[plant.<kind>]`` table; ConfigError naming ``plant.<kind>``
        where this plant takes none."""
        if self.params is None:
            field = f"plant.{check.key_name(kind)}"
            raise ConfigError(field, f"plant {kind!r} takes no parameters (no [{field}] table)")
        return self.params.from_dict(table)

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
    "mujoco": PlantSpec("exact", mujoco_plant, ("mujoco", MISSING), MujocoParams),
}


def register_plant(name: str, spec: PlantSpec, replace: bool = False) -> None:
    """Register ``spec`` as the plant ``name`` (what ``[plant] kind`` and ``--plant`` name);
    a name taken is refused unless ``replace``."""
    check.plain_name("name", name)
    if name == "kind":
        raise ConfigError("name", "'kind' is the [plant] key that names the plant; choose another name")
    check.instance("spec", spec, PlantSpec, "a trajtrack.plants.PlantSpec")
    if name in PLANTS and not replace:
        raise ConfigError("name", f"plant {name!r} is registered already (give replace=True to replace it)")
    PLANTS[name] = spec
