"""Generalized policy iteration on a discretised stochastic model (SPEC §2).

``GPI(scenario, **options)`` is the controller; ``solve_policy`` the solve API (used by
the CLI), returning a :class:`Solution` with ``stats``, ``save`` and ``load``.
"""

from .grid import PRESETS, Grid, resolve_grid
from .model import Model, build_model, cost_vector, transition_matrix
from .policy import GPI
from .solve import DEFAULTS, Solution, gpi, solve_policy

__all__ = ["DEFAULTS", "GPI", "Grid", "Model", "PRESETS", "Solution", "build_model", "cost_vector",
           "gpi", "resolve_grid", "solve_policy", "transition_matrix"]
