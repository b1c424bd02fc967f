"""The GPI controller: solve (or load) the policy, then look it up online."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ...dynamics import error_step, to_error
from ...errors import ConfigError
from ...metrics import stage_cost
from ...scenario import Scenario, Weights
from .grid import Grid, nearest_index
from .model import axis_weights
from .solve import DEFAULTS, solve_policy

LOOKUPS = ("lookahead", "nearest")


class GPI:
    """Generalized policy iteration on a grid (SPEC §2), used online by table lookup.

    Options: ``grid`` ("default", "fine", a Grid or a .toml path), ``transitions``
    ("interp" or "gaussian"), ``lookup`` ("lookahead": a one-step lookahead at the
    continuous error state over the grid's finer lookahead controls, with V_{t+1}
    interpolated multilinearly and expected over the motion noise; "nearest": the control
    of the nearest grid node), ``cache`` (bool), ``backend`` ("numba", "numpy" or "ray"),
    ``workers`` (Ray actors with backend "ray"; ignored otherwise),
    ``evaluations`` (m), ``tol``, ``max_iterations``, ``weights`` (default: the
    scenario's), ``progress`` (bool: a tqdm bar during the solve), ``collision_penalty``
    and ``margin`` (m). See :func:`solve_policy`.
    """

    name = "gpi"
    statuses = ("ok",)

    def __init__(self, scenario: Scenario, grid: Grid | str | Path = DEFAULTS["grid"],
                 transitions: str = DEFAULTS["transitions"], lookup: str = "lookahead",
                 cache: bool = True, backend: str = DEFAULTS["backend"],
                 evaluations: int = DEFAULTS["evaluations"], tol: float = DEFAULTS["tol"],
                 max_iterations: int = DEFAULTS["max_iterations"], weights: Weights | None = None,
                 progress: bool = True, collision_penalty: float = DEFAULTS["collision_penalty"],
                 margin: float = DEFAULTS["margin"], workers: int = DEFAULTS["workers"]) -> None:
        if lookup not in LOOKUPS:
            raise ConfigError("lookup", f"must be one of {', '.join(LOOKUPS)}, got {lookup!r}")
        for name, value in (("cache", cache), ("progress", progress)):
            if not isinstance(value, bool):
                raise ConfigError(name, f"must be true or false, got {value!r}")
        if weights is not None and not isinstance(weights, Weights):
            raise ConfigError("weights", f"must be a trajtrack.Weights, got {type(weights).__name__}")
        self.scenario = scenario
        self.weights = weights or scenario.weights
        self.lookup = lookup
        self.solution = solve_policy(scenario, grid=grid, transitions=transitions, backend=backend,
                                     evaluations=evaluations, tol=tol, max_iterations=max_iterations,
                                     weights=self.weights, collision_penalty=collision_penalty,
                                     margin=margin, cache=cache, progress=progress, workers=workers)
        times = self.solution.stats["time_s"]
        self.build_time_s = float(times["load"] if self.solution.stats.get("cache") == "hit" else times["solve"])
        g = self.solution.grid
        self._nodes = (g.x_nodes, g.y_nodes, g.theta_nodes)
        self._table = self.solution.controls()
        v, om = g.lookahead_controls(scenario)
        self._v, self._om = v, om
        self._uv = np.stack([v, np.zeros_like(v)], axis=-1)
        self._uw = np.stack([np.zeros_like(om), om], axis=-1)
        self._ucost = stage_cost(np.zeros(3), np.stack(np.meshgrid(v, om, indexing="ij"), axis=-1), self.weights)
        self.status = "ok"

    def reset(self) -> None:
        """Nothing to reset: the policy is stationary in the (periodic) time index."""
        self.status = "ok"

    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        sc = self.scenario
        e = to_error(np.asarray(state, dtype=float), sc.ref(t))
        if self.lookup == "nearest":
            return self._table[(t % sc.period_steps,) + self.node(e)].copy()
        k, l = np.unravel_index(int(np.argmin(self.q_values(t, e))), self._ucost.shape)
        return np.array([self._v[k], self._om[l]])

    def node(self, e: np.ndarray) -> tuple[int, int, int]:
        """Nearest grid node (θ̃ index, p̃x index, p̃y index) of an error state e (3,)."""
        xn, yn, thn = self._nodes
        a = int(round((e[2] + math.pi) / (2 * math.pi) * len(thn))) % len(thn)
        return a, int(nearest_index(xn, e[0])), int(nearest_index(yn, e[1]))

    def q_values(self, t: int, e: np.ndarray) -> np.ndarray:
        """Lookahead Q(u) = uᵀRu + γ E V_{t+1}(e'(u) + w), shape (lookahead_nv, lookahead_nomega);
        V_{t+1} is interpolated multilinearly and the expectation over w is exact for the
        interpolant (the "interp" factors at the continuous mean)."""
        sc = self.scenario
        nt = sc.period_steps
        r, r_next = sc.ref(t), sc.ref(t + 1)
        V = self.solution.V[(t + 1) % nt]
        na, nx, ny = V.shape
        xn, yn, thn = self._nodes
        mx = error_step(e, self._uv, r, r_next, sc.dt)                  # (nv', 3): depends on v only
        mth = error_step(e, self._uw, r, r_next, sc.dt)[:, 2]           # (nω',): depends on ω only
        sx, sy, st = sc.sigma
        X = axis_weights(mx[:, 0], xn, sx, "interp")
        Y = axis_weights(mx[:, 1], yn, sy, "interp")
        TH = axis_weights(mth, thn, st, "interp", period=2 * math.pi)
        ix = np.minimum(X.lo[:, None] + np.arange(X.w.shape[1]), nx - 1)
        iy = np.minimum(Y.lo[:, None] + np.arange(Y.w.shape[1]), ny - 1)
        A = np.einsum("avij,vi,vj->va", V[:, ix[:, :, None], iy[:, None, :]], X.w, Y.w)   # (nv', na)
        ia = (TH.lo[:, None] + np.arange(TH.w.shape[1])) % na
        EV = np.einsum("vlk,lk->vl", A[:, ia], TH.w)
        return self._ucost + self.weights.gamma * EV

    def info(self) -> dict[str, Any]:
        """Solve statistics (see :func:`solve_policy`)."""
        return self.solution.stats
