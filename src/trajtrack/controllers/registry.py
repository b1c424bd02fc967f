"""The registered controllers (name -> class), loaded on first use, and the one check of a
controller name."""

from __future__ import annotations

import importlib
from typing import Any

from .. import validation as check
from ..errors import ConfigError


class _Registry(dict):
    """A dict of name -> controller class whose entries may be given as "module:Class"
    (relative to this package) and are imported on first access."""

    def __getitem__(self, name: str) -> type:
        value = super().__getitem__(name)
        if isinstance(value, str):
            module, cls = value.split(":")
            value = getattr(importlib.import_module(module, __package__), cls)
            super().__setitem__(name, value)
        return value

    def get(self, name: str, default: Any = None) -> Any:
        return self[name] if name in self else default

    def values(self):
        return [self[k] for k in self]

    def items(self):
        return [(k, self[k]) for k in self]


REGISTRY: dict[str, type] = _Registry(simple=".simple:SimpleController", cec=".cec:CEC", gpi=".gpi:GPI",
                                     hybrid=".hybrid:Hybrid")


def check_name(name: Any, field: str = "controller") -> str:
    """``name`` if it names a registered controller, else ConfigError naming ``field``."""
    if not isinstance(name, str) or name not in REGISTRY:
        raise ConfigError(field, f"unknown controller {check.shown(name)} (choose from {', '.join(REGISTRY)})")
    return name


def controller_class(name: Any, field: str = "controller") -> type:
    """The registered class of controller ``name`` (see :func:`check_name`)."""
    return REGISTRY[check_name(name, field)]


def check_options(name: Any, options: dict[str, Any], field: str = "controller") -> None:
    """Check keyword ``options`` of controller ``name`` against the settings its class
    declares (``settings_type``), without building it; ConfigError names a bad option."""
    settings_type = vars(controller_class(name, field)).get("settings_type")
    check.instance("options", options, dict, "a dict of keyword options")
    if settings_type is not None:
        settings_type.make(**options)
