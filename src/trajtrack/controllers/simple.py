"""The proportional baseline of the course starter code (SPEC §2)."""

from __future__ import annotations

import numpy as np

from ..dynamics import wrap
from ..scenario import Scenario


class SimpleController:
    """v = clip(k_v·‖p − r‖), ω = clip(k_ω·wrap(α − θ)), gains in 1/s."""

    name = "simple"
    statuses = ("ok",)
    build_time_s = 0.0

    def __init__(self, scenario: Scenario, k_v: float = 0.55, k_omega: float = 1.0) -> None:
        self.scenario = scenario
        self.k_v = float(k_v)
        self.k_omega = float(k_omega)
        self.status = "ok"

    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        sc = self.scenario
        r = sc.ref(t)
        v = self.k_v * float(np.hypot(state[0] - r[0], state[1] - r[1]))
        w = self.k_omega * wrap(float(r[2] - state[2]))
        return np.array([min(max(v, sc.v_min), sc.v_max), min(max(w, sc.omega_min), sc.omega_max)])
