"""CEC with GPI's value as its tail: a :class:`~trajtrack.controllers.cec.CEC` whose
terminal cost is the solved GPI value V(t + T, e_T) of the scenario
(:class:`ValueTerminal`), so a short horizon sees the long run and the noise. Composed,
not inherited: the hybrid's own settings hold CEC's, the value's solve and its weight."""

from __future__ import annotations

import dataclasses
import functools
import time
import warnings
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from .. import validation as check
from ..errors import ConfigError
from ..scenario import Scenario, Weights
from .base import Controller, check_scenario
from .cec import CEC
from .cec_settings import CECSettings, check_fits
from .compiled import compile_seconds
from .gpi.model import off_grid_weight
from .gpi.settings import SolverSettings
from .gpi.solve import Solution, solve_policy
from .settings import Settings
from .terminal import TerminalCost
from .value_kernel import ValueKernel
from .value_tail import smooth_spline, value_table, value_tail

DEFAULT_GPI = SolverSettings(margin=0.0)   # the value's solve: the NLP keeps CEC's margins
DEFAULT_CEC = CECSettings(horizon=5, terminal_weight=0.0, retry_max_iter=300, route=False)
OWN = ("gpi", "value_weight", "cache", "progress")
FROM_CEC = ("design", "plan", "route", "objective", "parameters", "reference_window", "n_builds", "compiled")
DOCS = {   # what CEC's options mean, or default to, in the hybrid
    "horizon": "T, the stages of the NLP before the value tail.",
    "weights": "The cost weights of the stages and of the value's solve (None: the scenario's).",
    "terminal_weight": "w_T of a quadratic terminal cost added to the value tail.",
    "route": "Must be False: the value is of the errors from the reference, and finds the detours a route would give.",
}


@dataclass(frozen=True)
class HybridSettings(Settings):
    """The hybrid's options, given flat: CEC's (:class:`CECSettings`, with the defaults of
    ``DEFAULT_CEC``), its own, and the value solve's ``grid`` and ``transitions``."""

    controller = "hybrid"
    GPI_OPTIONS: ClassVar[tuple[str, ...]] = ("grid", "transitions")
    cec: CECSettings = DEFAULT_CEC
    """CEC's options (given flat)."""
    gpi: SolverSettings | dict = DEFAULT_GPI
    """The value's solve (:class:`SolverSettings`, or a table of its fields over the default, GPI's with ``margin``
    0: the NLP keeps CEC's margins). Its weights are the hybrid's; ``grid`` and ``transitions`` may also be given
    flat."""
    value_weight: float = 1.0
    """Scales the value tail."""
    cache: bool = True
    """Read and write the solved value in the cache."""
    progress: bool = True
    """A progress bar during the solve."""

    def __post_init__(self) -> None:
        cec = check.instance("cec", self.cec, CECSettings)
        if cec.route is not False:
            raise ConfigError("route", "must be false for the hybrid: its value is of the errors from the "
                                       "reference, and its stages track that too")
        gpi = self.gpi
        if not isinstance(gpi, SolverSettings):
            table = check.table("gpi", gpi)
            with check.within("gpi"):
                gpi = DEFAULT_GPI.with_options(**table)
        if gpi.weights is not None:
            raise ConfigError("gpi.weights", "must be left out: the value is solved in the hybrid's own weights "
                                             "(set weights)")
        check.set_fields(self, gpi=gpi, value_weight=check.weight("value_weight", self.value_weight),
                         cache=check.boolean("cache", self.cache), progress=check.boolean("progress", self.progress))

    @classmethod
    def option_names(cls) -> list[str]:
        """CEC's options, the hybrid's own, and the GPI options taken flat."""
        return CECSettings.option_names() + list(OWN) + list(cls.GPI_OPTIONS)

    @classmethod
    def option_docs(cls) -> dict[str, str]:
        """CEC's option docs (what they mean in the hybrid), the hybrid's own, the GPI ones."""
        gpi = SolverSettings.option_docs()
        own = {k: v for k, v in super().option_docs().items() if k != "cec"}
        return {**CECSettings.option_docs(), **DOCS, **own, **{k: f"Of the value's solve: {gpi[k]}" for k in
                                                               cls.GPI_OPTIONS}}

    def option(self, name: str) -> Any:
        """Option ``name``: the hybrid's own, the value solve's or CEC's."""
        if name in OWN:
            return getattr(self, name)
        return getattr(self.gpi, name) if name in self.GPI_OPTIONS else getattr(self.cec, name)

    def with_options(self, **options: Any) -> "HybridSettings":
        """A copy with flat keyword ``options`` changed, each where it belongs; ``grid`` and
        ``transitions`` go to ``gpi`` (given both flat and in a ``gpi`` table, they are
        refused: one value for one thing)."""
        for key in options:
            if key not in self.option_names():
                raise self._unknown(key)
        gpi = {k: options.pop(k) for k in self.GPI_OPTIONS if k in options}
        table = options.get("gpi")
        twice = [k for k in gpi if isinstance(table, dict) and k in table]
        if twice:
            raise ConfigError(twice[0], f"is also given as gpi.{twice[0]}: set one of them")
        own = {k: options.pop(k) for k in OWN if k in options}
        out = dataclasses.replace(self, cec=self.cec.with_options(**options) if options else self.cec, **own)
        return dataclasses.replace(out, gpi=out.gpi.with_options(**gpi)) if gpi else out

    def fits(self, scenario: Scenario) -> None:
        """CEC's :func:`~trajtrack.controllers.cec_settings.check_fits`."""
        check_fits(scenario, self.cec)

    def to_dict(self) -> dict[str, Any]:
        """Flat, as the options are written."""
        d = super().to_dict()
        return {**d.pop("cec"), **d}


class ValueTerminal(TerminalCost):
    """γ^T·(value_weight·Ṽ_τ(e_T) + w_T·(p̃_Tᵀ Q p̃_T + q h(θ̃_T))), τ = (t + T) mod nt:
    Ṽ the B-spline of the solved V of ``solution``
    (:func:`~trajtrack.controllers.value_tail.value_table`), extended off the grid by
    κ‖p̃ − clip(p̃)‖², κ = max(Q)/(1 − γ) (the cost of keeping that error forever). τ is an
    NLP parameter, so the NLP is built once. On compiled code Ṽ is the C kernel
    ``kernel`` (:class:`~trajtrack.controllers.value_kernel.ValueKernel`); otherwise
    ``value``, CasADi's B-spline Function; the other is None."""

    def __init__(self, solution: Solution, s: HybridSettings, weights: Weights, period_steps: int) -> None:
        self.solution, self.settings, self.weights, self.period_steps = solution, s, weights, period_steps
        self._knots, self._coeffs, self.pitch = value_table(solution)
        self.kappa = off_grid_weight(weights)
        self.kernel: ValueKernel | None = None
        self.value: ca.Function | None = None

    def prepare(self, compiled: bool) -> None:
        """On compiled code, the C kernel (made once); a kernel that cannot be built warns and
        keeps CasADi's B-spline Functions on the virtual machine ("auto"), or raises
        ConfigError naming ``compiled`` (True)."""
        if self.kernel is None and compiled:
            try:
                self.kernel = ValueKernel(self._knots, self._coeffs)
            except (RuntimeError, OSError) as exc:
                reason = next((line for line in reversed(str(exc).splitlines()) if line.strip()), "failed")
                if self.settings.cec.compiled is True:
                    raise ConfigError("compiled", f"could not compile the value kernel: {reason}") from None
                warnings.warn(f"could not compile the value kernel ({reason}); solving without "
                              "compiled code", RuntimeWarning, stacklevel=5)
        if self.kernel is None and self.value is None:
            self.value = smooth_spline("value", self._knots, self._coeffs)

    def __getstate__(self) -> dict:
        """Pickled without CasADi's B-spline Functions (serialised, hundreds of MB on the
        default grid); they are made again where it is loaded."""
        return {**self.__dict__, "value": None, "spline": self.value is not None}

    def __setstate__(self, state: dict) -> None:
        spline = state.pop("spline")
        self.__dict__.update(state)
        if spline:
            self.value = smooth_spline("value", self._knots, self._coeffs)

    def problem(self, w: ca.SX, p: ca.SX, J: ca.SX, g: ca.SX, e_T: ca.SX, quadratic: ca.SX,
                discount: float) -> dict[str, Any]:
        """With the kernel, all SX, the kernel a call node and its table id a parameter
        (compiled whole, as CEC's); else the stages as one SX function inside an MX problem
        whose tail is the B-spline Function (which has no SX form). κ is a parameter too, so
        the NLP depends on no weight."""
        if self.kernel is not None:
            tau, kappa, table = ca.SX.sym("tau"), ca.SX.sym("kappa"), ca.SX.sym("table")
            W, P, e = w, ca.vertcat(p, tau, kappa, table), e_T
            spline = functools.partial(self.kernel, table=table)
        else:
            W, P0, tau, kappa = ca.MX.sym("w", w.numel()), ca.MX.sym("p", p.numel()), ca.MX.sym("tau"), ca.MX.sym("kappa")
            J, g, e, quadratic = ca.Function("stages", [w, p], [J, g, e_T, quadratic])(W, P0)
            P, spline = ca.vertcat(P0, tau, kappa), self.value
        tail = self.settings.value_weight * value_tail(spline, self.pitch, tau, e, self.solution.grid.extent, kappa)
        return {"x": W, "p": P, "f": J + discount * tail + quadratic, "g": g}

    def parameters(self, t: int) -> np.ndarray:
        """τ = (t + T) mod nt, the value slice at the end of the horizon (CEC's sub-step
        ``lag`` shifts the planned reference only), κ, and the kernel's table id if it has one."""
        tau = float((t + self.settings.cec.horizon) % self.period_steps)
        return np.array([tau, self.kappa] if self.kernel is None else [tau, self.kappa, float(self.kernel.id)])


class Hybrid(Controller):
    """CEC whose terminal cost is GPI's value (:class:`ValueTerminal`); options:
    :class:`HybridSettings`. The stage costs use the hybrid's weights (the scenario's
    unless given), the ones V is solved in.

    ``cec`` is the CEC it runs (its ``design``, ``plan``, ``route``, ``objective``),
    ``terminal`` its :class:`ValueTerminal` (``solution``, the GPI
    :class:`~trajtrack.controllers.gpi.Solution`, solved or loaded from the cache; ``kernel``
    or ``value``); ``build_time_s`` covers the GPI solve (or load), the spline fit and the
    NLP build.
    """

    name = "hybrid"
    statuses = CEC.statuses
    settings_type = HybridSettings
    tuning_space = {"horizon": ("randint", 3, 11), "value_weight": ("loguniform", 0.3, 3.0)}

    def __init__(self, scenario: Scenario, settings: HybridSettings | None = None, **options: Any) -> None:
        scenario = check_scenario(scenario)
        s = HybridSettings.make(settings, scenario, **options)
        weights = s.cec.weights or scenario.weights
        s = self.settings = dataclasses.replace(s, cec=dataclasses.replace(s.cec, weights=weights))
        t0, c0 = time.perf_counter(), compile_seconds()
        solution = solve_policy(scenario, dataclasses.replace(s.gpi, weights=weights), cache=s.cache,
                                progress=s.progress, controller=self.name)
        self.terminal = ValueTerminal(solution, s, weights, scenario.period_steps)
        prepared = time.perf_counter() - t0
        self.cec = CEC(scenario, s.cec, terminal=self.terminal)
        super().__init__(scenario, weights)
        self.build_time_s = prepared + self.cec.build_time_s
        self.compile_time_s = compile_seconds() - c0

    @classmethod
    def resolved_options(cls, scenario: Scenario, settings: HybridSettings) -> dict[str, Any]:
        """CEC's resolved options, the weights the scenario's unless given."""
        return {**CEC.resolved_options(scenario, settings.cec), "weights": settings.cec.weights or scenario.weights}

    @property
    def solution(self) -> Solution:
        """The GPI solution whose value is the tail."""
        return self.terminal.solution

    def __getattr__(self, name: str) -> Any:
        """What it shows of its CEC: ``design``, ``plan``, ``route``, ``objective``,
        ``parameters``, ``reference_window``, ``n_builds``, ``compiled``."""
        if name in FROM_CEC and "cec" in self.__dict__:
            return getattr(self.__dict__["cec"], name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def reset(self) -> None:
        super().reset()
        self.cec.reset()

    def report(self) -> dict[str, Any]:
        return {**self.cec.report(), "compile_time_s": self.compile_time_s}

    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        u = self.cec(t, state)
        self.status = self.cec.status
        return u
