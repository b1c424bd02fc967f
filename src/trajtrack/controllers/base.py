"""The controller contract (docs/problem.md §6): everything the simulator and the reports
read from a controller, written down once.

A controller is built for one scenario and called as ``ctrl(t, state) -> (v, ω)``. It
declares ``name`` and ``statuses`` (every status it can report, the first being the
normal one), and holds ``scenario``, ``weights`` (the cost weights it optimises; the
scenario's unless given), ``build_time_s`` (one-off set-up time in s) and, after each
call, ``status``. ``reset()`` is called before every run. What a run reports of the
controller beyond that comes from :meth:`Controller.report` (CEC and the hybrid: whether
they run compiled code, and their resolved design).

A plain function ``f(t, state)`` is accepted where a controller is expected through
:func:`as_controller`. :func:`control` is the one check of a control (v, ω), used on every
controller output and every Gymnasium action; :func:`call_input` the check of a call's
``(t, state)``, :func:`check_scenario` that of a scenario argument.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Callable, ClassVar

import numpy as np

from .. import validation as check
from ..errors import ConfigError
from ..scenario import Scenario, Weights

_REAL_KINDS = "iuf"  # numpy dtype kinds of real numbers: signed, unsigned, float


def control(value: Any, field: str = "control") -> np.ndarray:
    """``value`` as a control (v, ω) in m/s and rad/s: a float array of shape (2,), from two
    real numbers (a sequence of two ints or floats, or an integer or float array of shape
    (2,)); not bools, complex numbers, strings or objects. Non-finite numbers pass (the
    caller decides what they mean); anything else is a ConfigError naming ``field``."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        a = None
    ok = a is not None and a.dtype.kind in _REAL_KINDS and a.shape == (2,)
    if ok and not isinstance(value, np.ndarray):  # a bool among ints is an int to numpy
        ok = not any(np.asarray(v).dtype.kind == "b" for v in value)
    if not ok:
        raise ConfigError(field, f"must be two real numbers (v, ω), e.g. a float array of shape (2,), "
                                 f"got {check.shown(value)}")
    return a.astype(float)


def check_scenario(scenario: Any) -> Scenario:
    """``scenario`` if it is a Scenario, else ConfigError naming ``scenario``."""
    return check.instance("scenario", scenario, Scenario, "a trajtrack.Scenario")


def call_input(t: Any, state: Any) -> tuple[int, np.ndarray]:
    """A controller call's step index ``t`` (an integer >= 0) and ``state`` (three finite
    numbers x, y in m and θ in rad, returned as a float array of shape (3,)); ConfigError
    naming ``t`` or ``state`` otherwise."""
    return check.integer("t", t, 0, check.MOST_SEED), np.array(check.vector("state", state, 3))


class Controller(ABC):
    """Base class of every controller; see the module docstring for the contract."""

    name: ClassVar[str] = ""
    statuses: ClassVar[tuple[str, ...]] = ("ok",)
    tuning_space: ClassVar[dict[str, tuple[str, float, float]] | None] = None
    """What ``trajtrack tune`` searches besides the cost weights: option -> ("uniform" |
    "loguniform" | "randint", low, high) (randint: low ≤ n < high); None: not tunable (a
    tunable controller takes a ``weights`` option)."""

    def __init__(self, scenario: Scenario, weights: Weights | None = None) -> None:
        self.scenario = check_scenario(scenario)
        self.weights: Weights = (scenario.weights if weights is None
                                 else check.instance("weights", weights, Weights, "a trajtrack.Weights"))
        self.build_time_s = 0.0
        self.status = self.statuses[0]

    def reset(self) -> None:
        """Forget everything from a previous run (called by the simulator before each run)."""
        self.status = self.statuses[0]

    @property
    def own_weights(self) -> Weights | None:
        """The controller's weights where they differ from the scenario's, else None."""
        return None if self.weights == self.scenario.weights else self.weights

    @classmethod
    def resolved_options(cls, scenario: Scenario, settings: Any) -> dict[str, Any]:
        """What options of ``settings`` (this controller's settings) resolve to on
        ``scenario``, where that is not their value ("auto", None); here none."""
        return {}

    def report(self) -> dict[str, Any]:
        """What a run's metrics.json says of this controller beyond its statuses:
        ``compiled`` (whether it runs compiled code), ``compile_time_s`` (the part of
        ``build_time_s`` spent compiling C; 0 when it was found in the cache) and ``design``
        (its resolved options as plain data, or None)."""
        return {"compiled": False, "compile_time_s": 0.0, "design": None}

    @abstractmethod
    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        """Control (v, ω) in m/s and rad/s for step index t and state (x, y, θ)."""


class FunctionController(Controller):
    """A plain function ``f(t, state) -> (v, ω)`` as a controller (status always "ok"); what
    it returns is checked by the simulator (:func:`control`)."""

    def __init__(self, scenario: Scenario, fn: Callable[[int, np.ndarray], Any]) -> None:
        super().__init__(scenario)
        if not callable(fn):
            raise ConfigError("fn", f"must be a function (t, state) -> (v, ω), got {check.shown(fn)}")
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
    raise ConfigError("controller", f"must be a Controller or a function (t, state) -> (v, ω), "
                                    f"got {check.shown(ctrl)}")
