"""GPI's options as values: :class:`SolverSettings` (what determines the solved policy, and
how to compute it) and :class:`GPISettings` (the controller: the solver's settings plus the
online lookup). Keyword options are flat, e.g. ``GPI(sc, grid="fine", lookup="nearest")``;
each goes to the dataclass that owns it."""

from __future__ import annotations

import dataclasses
import importlib.util
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ... import validation as check
from ..settings import Settings, auto_or, check_risk, check_weights
from ...errors import ConfigError
from ...scenario import Weights
from .grid import Grid, resolve_grid
from .kernels import BACKENDS
from .windows import SCHEMES

SOLVER_BACKENDS = (*BACKENDS, "ray")  # "ray": the numba kernel on θ̃-sharded Ray actors
LOOKUPS = ("lookahead", "nearest")
# how a policy is computed, not what it is: left out of the cache key
RUNTIME_FIELDS = ("backend", "workers")
MAX_EVALUATIONS = 1_000     # evaluation sweeps per improvement
MAX_ITERATIONS = 100_000    # improvement sweeps
MAX_WORKERS = 1_024         # Ray actors


@dataclass(frozen=True)
class SolverSettings(Settings):
    """The GPI solve (see :func:`~trajtrack.controllers.gpi.solve_policy`)."""

    controller = "gpi"
    grid: Grid | str | Path | dict = "default"
    """The grid: "default", "fine", a Grid, a .toml path or a grid table."""
    transitions: str = "interp"
    """The transition model: "interp" or "gaussian"."""
    evaluations: int = 4
    """m, the evaluation sweeps per improvement."""
    tol: float = 1e-3
    """Stop when an improvement sweep changes no control and V by less than tol."""
    max_iterations: int = 50
    """The most improvement sweeps."""
    collision_penalty: float | str = "auto"
    """Added to the stage cost where p̃ + r_t lies within ``margin`` of an obstacle or of the workspace border; "auto":
    (max stage cost on the grid) / (1 − γ), the most any policy can lose by tracking badly forever
    (:func:`~trajtrack.controllers.gpi.model.auto_penalty`)."""
    margin: float | str = "auto"
    """The collision penalty's margin (m); "auto": the most a full step's chord dips past an obstacle grown by the
    robot's radius (√(R² + (v_max·Δ)²/4) − R past a disc of inflated radius R, less past a box's right-angled
    corners) plus 1.5 σ of one-step noise (:func:`~trajtrack.controllers.gpi.model.auto_margin`)."""
    weights: Weights | None = None
    """The cost weights (None: the scenario's)."""
    backend: str = "numba"
    """"numba", "numpy" or "ray" (the numba kernel on ``workers`` Ray actors): the same result and cache entry."""
    workers: int = 2
    """Ray actors of the "ray" backend."""

    def __post_init__(self) -> None:
        check.set_fields(
            self, grid=resolve_grid(self.grid), transitions=check.one_of("transitions", self.transitions, SCHEMES),
            evaluations=check.integer("evaluations", self.evaluations, 0, MAX_EVALUATIONS),
            tol=check.positive("tol", self.tol),
            max_iterations=check.integer("max_iterations", self.max_iterations, 1, MAX_ITERATIONS),
            collision_penalty=auto_or(self.collision_penalty, "collision_penalty", check.weight),
            margin=auto_or(self.margin, "margin", lambda f, v: check.length(f, v, zero=True)),
            weights=check_weights(self.weights),
            backend=check.one_of("backend", self.backend, SOLVER_BACKENDS),
            workers=check.integer("workers", self.workers, 1, MAX_WORKERS))
        if self.backend == "ray" and importlib.util.find_spec("ray") is None:
            raise ConfigError("backend", "ray needs Ray: pip install 'trajtrack[ray]'")

    def problem_dict(self, weights: Weights) -> dict[str, Any]:
        """What determines the solution, with the weights resolved to ``weights``."""
        d = {k: v for k, v in self.to_dict().items() if k not in RUNTIME_FIELDS}
        return {**d, "weights": weights.to_dict()}


@dataclass(frozen=True)
class GPISettings(Settings):
    """The GPI controller: the solve and the online lookup."""

    controller = "gpi"
    solver: SolverSettings = field(default_factory=SolverSettings)
    """The solve (:class:`SolverSettings`; its options are given flat)."""
    lookup: str = "lookahead"
    """"lookahead": a one-step Bellman lookahead at the continuous error state over the grid's finer lookahead
    controls; "nearest": the control of the nearest grid node."""
    risk: float | str | None = "auto"
    """ε per step: the lookahead keeps only controls whose step is unsafe with probability at most ε (the bound of
    :func:`~trajtrack.problem.segment_risk` on p_t → p_{t+1}), else takes the least risky (status "over_risk"; of
    equally risky ones the clearest, then the one heading most directly away from the nearest obstacle or side);
    "auto": 1/(1000·steps); None: off; "nearest" ignores it."""
    cache: bool = True
    """Read and write solved policies in the cache."""
    progress: bool = True
    """A progress bar during the solve."""

    def __post_init__(self) -> None:
        check.set_fields(self, solver=check.instance("solver", self.solver, SolverSettings),
                         lookup=check.one_of("lookup", self.lookup, LOOKUPS),
                         risk=auto_or(self.risk, "risk", check_risk, none=True),
                         cache=check.boolean("cache", self.cache), progress=check.boolean("progress", self.progress))

    @classmethod
    def option_names(cls) -> list[str]:
        """Flat keyword options: the controller's own and the solver's."""
        return [n for n in check.field_names(cls) if n != "solver"] + SolverSettings.option_names()

    @classmethod
    def option_docs(cls) -> dict[str, str]:
        """The controller's and the solver's option docs, flat."""
        return {**SolverSettings.option_docs(), **super().option_docs()}

    def option(self, name: str) -> Any:
        """Option ``name``, the controller's own or the solver's."""
        return getattr(self, name) if name in check.field_names(GPISettings) else getattr(self.solver, name)

    def with_options(self, **options: Any) -> "GPISettings":
        """A copy with flat keyword ``options`` changed, each in the dataclass that owns it."""
        own = {k: options.pop(k) for k in list(options) if k in check.field_names(GPISettings) and k != "solver"}
        for key in options:
            if key not in SolverSettings.option_names():
                raise self._unknown(key)
        solver = self.solver.with_options(**options) if options else self.solver
        return dataclasses.replace(self, solver=solver, **own)

    def to_dict(self) -> dict[str, Any]:
        """Flat, as the options are written."""
        d = super().to_dict()
        return {**d.pop("solver"), **d}
