"""Generalized policy iteration on a discretised stochastic model (docs/problem.md §4).

``GPI(scenario, **options)`` is the controller (options: :class:`GPISettings`);
``solve_policy`` the solve API (used by the CLI; options: :class:`SolverSettings`),
returning a :class:`Solution` with ``stats`` (:class:`SolveStats`), ``save`` and ``load``.
"""

from .grid import PRESETS, Grid, resolve_grid
from .dense import cost_vector, transition_matrix
from .model import Model, build_model, separable_means
from .windows import Factor
from .policy import GPI
from .settings import GPISettings, SolverSettings
from .solve import Solution, gpi, problem_key, solve_policy
from .stats import SolveStats

__all__ = ["Factor", "GPI", "GPISettings", "Grid", "Model", "PRESETS", "Solution", "SolveStats", "SolverSettings", "build_model",
           "cost_vector", "gpi", "problem_key", "resolve_grid", "separable_means", "solve_policy",
           "transition_matrix"]
