"""What a GPI solve, and the controller built on it, will hold in memory: estimated before
anything is allocated, from the arrays the grid and the scenario size (so a grid the
machine cannot hold is refused before the solve)."""

from __future__ import annotations

import numba
import numpy as np

from ...scenario import Scenario
from .grid import Grid
from .windows import window_bound
from .settings import SolverSettings


def memory_estimate(scenario: Scenario, settings: SolverSettings, controller: str | None = None) -> float:
    """Bytes at the peak of a solve with ``settings`` and of what ``controller`` ("gpi",
    "hybrid"; None: the solve alone) builds on its solution, estimated before anything is
    allocated from every array the grid and the scenario size: the model's tables (twice
    over: the tables and the means and windows they are built from; a third copy in Ray's
    object store), V and the policy, the kernels' work arrays (five slices per Numba
    thread); GPI's policy table (its controls) and one lookahead step
    (:func:`lookahead_bytes`); the hybrid's spline of V (the value, its 3 first and 6 second
    derivatives, in NumPy and in CasADi). A quarter on top for what is not counted
    (temporaries, Python objects)."""
    g, nt = settings.grid, scenario.period_steps
    states = nt * g.ntheta * g.nx * g.ny
    model = model_bytes(scenario, g, settings.transitions)
    solve = (3 if settings.backend == "ray" else 2) * model + 12 * states
    solve += 8 * g.nx * g.ny * (numba.config.NUMBA_NUM_THREADS * (5 * g.ntheta + 8) + 12 * g.ntheta)
    use = 0.0
    if controller == "gpi":
        use = 32 * states + lookahead_bytes(scenario, g)
    elif controller == "hybrid":
        use = 24 * 8 * (g.ntheta + 4) * g.nx * nt * (g.ny + 4)
    return 1.25 * (solve + use)


def _windows(scenario: Scenario, grid: Grid, scheme: str) -> tuple[int, int, int]:
    """Bounds on the window lengths (Kx, Ky, Kθ) of the transition factors under ``scheme``."""
    sx, sy, st = scenario.sigma
    return (window_bound(grid.x_nodes, sx, scheme), window_bound(grid.y_nodes, sy, scheme),
            window_bound(grid.theta_nodes, st, scheme, period=2 * np.pi))


def model_bytes(scenario: Scenario, grid: Grid, scheme: str) -> float:
    """Bytes of the model's tables on ``grid``: the factors' windows (lo, cnt int32, K weights
    float64) per (t, θ̃, position factor, node) and per (t, θ̃, ω), and per (t or θ̃, p̃) the
    costs, the collision test against each disc and their temporaries."""
    nt, na, nx, ny = scenario.period_steps, grid.ntheta, grid.nx, grid.ny
    npos = grid.nv if scenario.model == "euler" else grid.nv * grid.nomega
    kx, ky, kt = _windows(scenario, grid, scheme)
    factors = nt * na * (npos * (nx * (8 * kx + 8) + ny * (8 * ky + 8)) + grid.nomega * (8 * kt + 8))
    return factors + (40 * na + (40 + 16 * len(scenario.obstacles)) * nt) * nx * ny


def lookahead_bytes(scenario: Scenario, grid: Grid) -> float:
    """Bytes of GPI's online lookahead over the (lookahead_nv × lookahead_nomega) controls:
    its tables (position factors, control costs) and one step's arrays, per position factor
    (lookahead_nv under "euler", every control under "exact") the successor means, factors and
    the gathered V windows (ntheta·Kx·Ky), per control the θ̃ windows, Q and the risks."""
    controls = grid.lookahead_nv * grid.lookahead_nomega
    npos = grid.lookahead_nv if scenario.model == "euler" else controls
    kx, ky, kt = _windows(scenario, grid, "interp")
    per_position = 8 * (grid.ntheta * (kx * ky + 1) + 4 * (kx + ky) + 24 + 6 * len(scenario.obstacles))
    return npos * per_position + controls * 8 * (kt + 12)
