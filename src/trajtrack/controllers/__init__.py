"""Controllers and the registry the command line reads (name -> class)."""

from __future__ import annotations

from .base import Controller
from .simple import SimpleController

REGISTRY: dict[str, type] = {
    "simple": SimpleController,
}

__all__ = ["Controller", "SimpleController", "REGISTRY"]
