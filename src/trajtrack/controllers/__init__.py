"""Controllers: the contract (base), the registry the command line reads (name -> class;
:func:`register` adds one) and the four controllers, imported on first use (CEC needs
CasADi, GPI Numba)."""

from __future__ import annotations

import importlib
from typing import Any

from ..scenario import Scenario
from .base import Controller, FunctionController, as_controller, check_scenario
from .registry import DEFAULT, REGISTRY, check_name, check_options, controller_class, option_names, register, settings_of

_LAZY = {"SimpleController": ".simple", "CEC": ".cec", "GPI": ".gpi", "Hybrid": ".hybrid"}


def make_controller(name: str, scenario: Scenario, /, **options: Any) -> Controller:
    """Build the registered controller ``name`` for ``scenario`` with keyword ``options``
    (or ``settings=`` a settings object). An unknown name or option raises ConfigError naming
    it (a scenario that is not a Scenario names ``scenario``), before anything is built."""
    check_options(name, options)
    check_scenario(scenario)
    return controller_class(name)(scenario, **options)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["CEC", "DEFAULT", "Controller", "FunctionController", "GPI", "Hybrid", "REGISTRY", "SimpleController", "as_controller",
           "check_name", "check_scenario", "check_options", "controller_class", "make_controller", "option_names",
           "register", "settings_of"]
