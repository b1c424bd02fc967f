"""What a controller is: ``ctrl(t, state) -> (v, ω)``, plus optional extras.

Optional attributes a controller may offer, read by the simulator:
``reset()`` (called before a run), ``status`` (after each call: one of ``statuses``,
e.g. "ok" or "fallback_plan"), ``statuses`` (every status it can report),
``build_time_s`` (one-off set-up time in s), ``name`` (short name for reports) and
``weights`` (the cost weights it was tuned with, when they differ from the scenario's).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        """Control (v, ω) in m/s and rad/s for step index t and state (x, y, θ)."""
        ...
