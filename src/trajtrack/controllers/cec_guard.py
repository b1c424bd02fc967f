"""CEC's guard (option ``guard`` κ): the speeds a plan's first step may take where its
noise-free chord meets an obstacle or leaves the workspace, or stands within the first
stage's margin of one."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..dynamics import MODELS, advance
from ..problem import segment_is_clear, segment_risk
from ..scenario import Scenario
from .cec_layout import Layout
from .settings import default_risk

GUARD_SPEEDS = 21   # speeds the guard checks, v_min to v_max


class Guard:
    """The guard of a CEC on ``scenario`` with factor ``kappa`` (0: off), per-step risk
    ``risk`` ε (None: the default risk) and the first stage's ``margin`` (m), within which
    a step's risk is above ε."""

    def __init__(self, scenario: Scenario, kappa: float, risk: float | None, margin: float) -> None:
        self.scenario, self.kappa, self.risk, self.margin = scenario, kappa, risk, margin
        self.speeds = np.linspace(scenario.v_min, scenario.v_max, GUARD_SPEEDS)

    def window(self, state: np.ndarray, u: np.ndarray) -> tuple[float, float] | None:
        """The window of speeds [v_lo, v_hi] (m/s) the first step under u = (v, ω) must keep
        to, or None. A speed's risk is the bound of :func:`~trajtrack.problem.segment_risk`
        on its segment to the noise-free successor (ω kept, σ the position noise); allowed are
        those within max(ε, κ·least); the window is the run of allowed grid speeds nearest v,
        widened by half a grid step. It is imposed where u's own risk is above that and
        u's noise-free chord meets an obstacle or leaves the workspace, or, where the chord
        comes within ``margin`` of one without meeting it (a plan that stands by an obstacle,
        the noise carrying it in), where the window lies above v: a faster step, never a slower one."""
        sc, v = self.scenario, self.speeds
        if not self.kappa:
            return None
        a = (state[0], state[1])
        dx, dy, _ = MODELS[sc.model](float(state[2]), float(u[0]), float(u[1]), sc.dt, math.cos, math.sin)
        b = (state[0] + dx, state[1] + dy)
        if segment_is_clear(sc, a, b, self.margin):
            return None
        speeds = np.append(v, u[0])
        q = advance(np.broadcast_to(state, (len(speeds), 3)), np.stack([speeds, np.full_like(speeds, u[1])], axis=1),
                    sc.dt, sc.model)[:, :2]
        r = segment_risk(sc, state[:2], q, float(max(sc.sigma[:2])))
        limit = max(self.risk or default_risk(sc), self.kappa * r[:-1].min())
        if r[-1] <= limit:
            return None
        ok = np.flatnonzero(r[:-1] <= limit)
        runs = np.split(ok, np.flatnonzero(np.diff(ok) > 1) + 1)
        run = min(runs, key=lambda run: np.abs(v[run] - u[0]).min())
        h = 0.5 * (v[1] - v[0])     # never lb = ub: fatrop falls back to its default options after a fixed variable
        lo, hi = float(max(v[run[0]] - h, sc.v_min)), float(min(v[run[-1]] + h, sc.v_max))
        if lo <= u[0] and segment_is_clear(sc, a, b):
            return None
        return lo, hi

    def guarded(self, state: np.ndarray, w: np.ndarray, layout: Layout, bounds: list[np.ndarray],
                solve: Callable[[np.ndarray], tuple[np.ndarray, float] | None]) -> tuple[np.ndarray, bool]:
        """(the solution w, False), or, where its first step is riskier than allowed, (``solve``
        again, from w with v_0 clipped, with v_0 bounded to the window in ``bounds`` [lbx,
        ubx, …], True); should that fail, w with v_0 clipped into the window. A bound of its
        own, not a row a slack could buy through: a plan that stood by an obstacle may not
        cut its chord through it."""
        window = self.window(state, w[layout.control(0)])
        if window is None:
            return w, False
        v0 = layout.speed(0)
        w = w.copy()
        w[v0] = min(max(w[v0], window[0]), window[1])
        lbx, ubx = bounds[0], bounds[1]
        lbx[v0], ubx[v0] = window
        try:
            again = solve(w)
        finally:
            lbx[v0], ubx[v0] = self.scenario.v_min, self.scenario.v_max
        return (w if again is None else again[0]), True

    def clip(self, state: np.ndarray, u: np.ndarray) -> np.ndarray:
        """u with its speed clipped into the window (u itself where there is none)."""
        window = self.window(state, u)
        if window is not None:
            u = u.copy()
            u[0] = min(max(u[0], window[0]), window[1])
        return u
