"""trajtrack: safe trajectory tracking for a differential-drive robot with CEC and GPI.

The short names below are imported on first use, so that ``import trajtrack.cli`` is
quick and the command installs its interrupt guard before NumPy and the rest load.
"""

import importlib
import sys
import types
from typing import Any

from .errors import ConfigError

__version__ = "0.1.0"

_LAZY = {"Obstacle": ".scenario", "Scenario": ".scenario", "Weights": ".scenario", "SimResult": ".simulate",
         "simulate": ".simulate", "RunMetrics": ".metrics"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _Package(types.ModuleType):
    """The package module: ``trajtrack.simulate`` stays the function, not the submodule
    that importing ``trajtrack.simulate`` would bind there."""

    def __setattr__(self, name: str, value: Any) -> None:
        if not (name in _LAZY and isinstance(value, types.ModuleType)):
            super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package

__all__ = ["ConfigError", "Obstacle", "RunMetrics", "Scenario", "SimResult", "Weights", "simulate", "__version__"]
