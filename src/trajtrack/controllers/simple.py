"""The proportional baseline of the course starter code (docs/problem.md §4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validation as check
from ..dynamics import wrap
from ..scenario import Scenario
from .base import Controller, call_input
from .settings import Settings


@dataclass(frozen=True)
class SimpleSettings(Settings):
    """The proportional baseline's gains."""

    controller = "simple"
    k_v: float = 0.55
    """Speed gain (1/s) on the distance to the reference point."""
    k_omega: float = 1.0
    """Turn-rate gain (1/s) on the heading error towards the reference point."""

    def __post_init__(self) -> None:
        check.set_fields(self, k_v=check.finite("k_v", self.k_v), k_omega=check.finite("k_omega", self.k_omega))


class SimpleController(Controller):
    """v = clip(k_v·‖p − r‖), ω = clip(k_ω·wrap(α − θ)); a call's ``t`` and ``state`` are
    checked (:func:`~trajtrack.controllers.base.call_input`)."""

    name = "simple"
    settings_type = SimpleSettings

    def __init__(self, scenario: Scenario, settings: SimpleSettings | None = None, **options) -> None:
        super().__init__(scenario)
        self.settings = SimpleSettings.make(settings, **options)

    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        t, state = call_input(t, state)
        sc, s = self.scenario, self.settings
        r = sc.ref(t)
        v = s.k_v * float(np.hypot(state[0] - r[0], state[1] - r[1]))
        w = s.k_omega * wrap(float(r[2] - state[2]))
        return np.array([min(max(v, sc.v_min), sc.v_max), min(max(w, sc.omega_min), sc.omega_max)])
