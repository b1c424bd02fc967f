"""The controller contract (docs/problem.md §6): everything the simulator and the reports
read from a controller, written down once.

A controller is built for one scenario and called as ``ctrl(t, state) -> (v, ω)``. It
declares ``name`` and ``statuses`` (every status it can report, the first being the
normal one), and holds ``scenario``, ``weights`` (the cost weights it optimises; the
scenario's unless tuned), ``build_time_s`` (one-off set-up time in s), ``compiled``
(whether its NLP runs on compiled C: CEC and the hybrid) and, after each call,
``status``. ``reset()`` is called before every run.

A plain function ``f(t, state)`` is accepted where a controller is expected through
:func:`as_controller`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Callable, ClassVar

import numpy as np

from ..errors import ConfigError
from ..scenario import Scenario, Weights


class Controller(ABC):
    """Base class of every controller; see the module docstring for the contract."""

    name: ClassVar[str] = ""
    statuses: ClassVar[tuple[str, ...]] = ("ok",)

    def __init__(self, scenario: Scenario, weights: Weights | None = None) -> None:
        self.scenario = scenario
        self.weights: Weights = weights or scenario.weights
        self.build_time_s = 0.0
        self.compiled = False
        self.status = self.statuses[0]

    def reset(self) -> None:
        """Forget everything from a previous run (called by the simulator before each run)."""
        self.status = self.statuses[0]

    @property
    def tuned_weights(self) -> Weights | None:
        """The controller's own weights where they differ from the scenario's, else None."""
        return None if self.weights == self.scenario.weights else self.weights

    @abstractmethod
    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        """Control (v, ω) in m/s and rad/s for step index t and state (x, y, θ)."""


class FunctionController(Controller):
    """A plain function ``f(t, state) -> (v, ω)`` as a controller (status always "ok")."""

    def __init__(self, scenario: Scenario, fn: Callable[[int, np.ndarray], Any]) -> None:
        super().__init__(scenario)
        self.fn = fn
        self.name = type(fn).__name__.lower()   # e.g. "function"

    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        return self.fn(t, state)


def as_controller(ctrl: Controller | Callable[[int, np.ndarray], Any], scenario: Scenario) -> Controller:
    """``ctrl`` itself if it is a Controller, a plain callable wrapped, else ConfigError."""
    if isinstance(ctrl, Controller):
        return ctrl
    if callable(ctrl):
        return FunctionController(scenario, ctrl)
    raise ConfigError("controller", f"must be a Controller or a function (t, state) -> (v, ω), got {ctrl!r}")
