"""Controllers and the registry the command line reads (name -> class)."""

from __future__ import annotations

import inspect
from typing import Any

from ..errors import ConfigError
from ..scenario import Scenario
from .base import Controller
from .cec import CEC
from .gpi import GPI
from .simple import SimpleController

REGISTRY: dict[str, type] = {
    "simple": SimpleController,
    "cec": CEC,
    "gpi": GPI,
}


def make_controller(name: str, scenario: Scenario, **options: Any) -> Controller:
    """Build the registered controller ``name`` for ``scenario`` with keyword ``options``.

    An unknown name or option raises ConfigError naming it.
    """
    if name not in REGISTRY:
        raise ConfigError("controller", f"unknown controller {name!r} (choose from {', '.join(REGISTRY)})")
    cls = REGISTRY[name]
    params = inspect.signature(cls).parameters
    if not any(p.kind is p.VAR_KEYWORD for p in params.values()):
        allowed = [k for k in params if k != "scenario"]
        for key in options:
            if key not in params or key == "scenario":
                raise ConfigError(f"option {key}", f"unknown option for controller {name!r} (allowed: {', '.join(allowed) or 'none'})")
    return cls(scenario, **options)


__all__ = ["CEC", "Controller", "GPI", "SimpleController", "REGISTRY", "make_controller"]
