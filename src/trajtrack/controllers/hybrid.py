"""CEC with GPI's value as its tail: the receding-horizon NLP of
:class:`~trajtrack.controllers.cec.CEC`, its terminal guess replaced by the solved GPI value
V(t + T, e_T) of the scenario, so a short horizon sees the long run and the noise."""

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
from .base import check_scenario
from .cec import CEC
from .cec_settings import CECSettings
from .gpi.settings import SolverSettings
from .gpi.solve import solve_policy
from .value_kernel import ValueKernel
from .value_tail import smooth_spline, value_table, value_tail


DEFAULT_GPI = SolverSettings(margin=0.0)   # the hybrid's GPI solve (see HybridSettings)


@dataclass(frozen=True)
class HybridSettings(CECSettings):
    """The hybrid's options: CEC's (:class:`CECSettings`) with the defaults below, and the
    value's solve."""

    controller = "hybrid"
    GPI_OPTIONS: ClassVar[tuple[str, ...]] = ("grid", "transitions")
    horizon: int = 5
    """T, the stages of the NLP before the value tail."""
    weights: Weights | None = None
    """The cost weights of the stages and of the value's solve (None: the scenario's)."""
    terminal_weight: float = 0.0
    """w_T of a quadratic terminal cost added to the value tail."""
    retry_max_iter: int = 300
    """The retry's iteration cap."""
    route: bool | str = False
    """Must be False: the value is of the errors from the reference, and finds the detours a route would give."""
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
        super().__post_init__()
        if self.route is not False:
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
        """The hybrid's own and CEC's options, and the GPI options taken flat."""
        return check.field_names(cls) + list(cls.GPI_OPTIONS)

    @classmethod
    def option_docs(cls) -> dict[str, str]:
        """CEC's and the hybrid's option docs, and those of the GPI options taken flat."""
        gpi = SolverSettings.option_docs()
        return {**super().option_docs(), **{k: f"Of the value's solve: {gpi[k]}" for k in cls.GPI_OPTIONS}}

    def option(self, name: str) -> Any:
        """Option ``name``; ``grid`` and ``transitions`` are the value solve's."""
        return getattr(self.gpi, name) if name in self.GPI_OPTIONS else getattr(self, name)

    def with_options(self, **options: Any) -> "HybridSettings":
        """A copy with keyword ``options`` changed; ``grid`` and ``transitions`` go to ``gpi``
        (given both flat and in a ``gpi`` table, they are refused: one value for one thing)."""
        gpi = {k: options.pop(k) for k in self.GPI_OPTIONS if k in options}
        table = options.get("gpi")
        twice = [k for k in gpi if isinstance(table, dict) and k in table]
        if twice:
            raise ConfigError(twice[0], f"is also given as gpi.{twice[0]}: set one of them")
        out = super().with_options(**options) if options else self
        return dataclasses.replace(out, gpi=out.gpi.with_options(**gpi)) if gpi else out


class Hybrid(CEC):
    """CEC whose terminal cost is GPI's value: at step t the NLP of :class:`CEC` with

        γ^T·(value_weight·Ṽ_τ(e_T) + w_T·(p̃_Tᵀ Q p̃_T + q h(θ̃_T))),   τ = (t + T) mod nt,

    Ṽ the B-spline of the solved V (:func:`~trajtrack.controllers.value_tail.value_table`),
    extended off the grid by κ‖p̃ − clip(p̃)‖², κ = max(Q)/(1 − γ) (the cost of keeping that
    error forever). τ is an NLP parameter, so the NLP is built once. The stage costs use the
    scenario's weights, the ones V was solved with. Options: :class:`HybridSettings`.

    ``solution`` is the GPI :class:`~trajtrack.controllers.gpi.Solution` (solved or loaded
    from the cache); ``kernel`` the spline in C (:class:`~trajtrack.controllers.value_kernel.ValueKernel`,
    on compiled code) or ``value`` the spline's CasADi Function (on the virtual machine), the
    other None; ``build_time_s`` covers the GPI solve (or load), the spline fit and the NLP
    build.
    """

    name = "hybrid"
    settings_type = HybridSettings
    tuning_space = {"horizon": ("randint", 3, 11), "value_weight": ("loguniform", 0.3, 3.0)}

    def __init__(self, scenario: Scenario, settings: HybridSettings | None = None, **options: Any) -> None:
        scenario = check_scenario(scenario)
        s = HybridSettings.make(settings, scenario, **options)
        s = dataclasses.replace(s, weights=self._weights(scenario, s))
        t0 = time.perf_counter()
        self.solution = solve_policy(scenario, dataclasses.replace(s.gpi, weights=s.weights), cache=s.cache,
                                     progress=s.progress, controller=self.name)
        self._knots, self._coeffs, self.pitch = value_table(self.solution)
        self.kappa = max(s.weights.Q) / (1.0 - s.weights.gamma)
        self.kernel: ValueKernel | None = None
        self.value: ca.Function | None = None
        prepared = time.perf_counter() - t0
        super().__init__(scenario, s)
        self.build_time_s += prepared

    @staticmethod
    def _weights(scenario: Scenario, settings: HybridSettings):
        """The weights of the stages and the value: the settings', else the scenario's."""
        return settings.weights or scenario.weights

    def _build(self) -> None:
        """CEC's build with the value tail: on compiled code, from the C kernel (made once); a
        kernel that cannot be built warns and keeps CasADi's B-spline Functions on the virtual
        machine ("auto"), or raises ConfigError naming ``compiled`` (True)."""
        s = self.settings
        if self.kernel is None and self.design.compiled:
            try:
                self.kernel = ValueKernel(self._knots, self._coeffs)
            except (RuntimeError, OSError) as exc:
                reason = next((line for line in reversed(str(exc).splitlines()) if line.strip()), "failed")
                if s.compiled is True:
                    raise ConfigError("compiled", f"could not compile the value kernel: {reason}") from None
                warnings.warn(f"could not compile the value kernel ({reason}); solving without "
                              "compiled code", RuntimeWarning, stacklevel=3)
        if self.kernel is None and self.value is None:
            self.value = smooth_spline("value", self._knots, self._coeffs)
        super()._build()

    def _nlp(self, w: ca.SX, p: ca.SX, J: ca.SX, g: ca.SX, e_T: ca.SX) -> dict[str, Any]:
        """CEC's problem with the value tail. With the kernel, all SX, the kernel a call node
        and its table id a last parameter (compiled whole, as CEC's); else the CEC stages as
        one SX function inside an MX problem whose tail is the B-spline Function (which has no
        SX form)."""
        s, wt = self.settings, self.weights
        if self.kernel is not None:
            tau, table = ca.SX.sym("tau"), ca.SX.sym("table")
            W, P, e = w, ca.vertcat(p, tau, table), e_T
            spline = functools.partial(self.kernel, table=table)
        else:
            W, P0, tau = ca.MX.sym("w", w.numel()), ca.MX.sym("p", p.numel()), ca.MX.sym("tau")
            J, g, e = ca.Function("stages", [w, p], [J, g, e_T])(W, P0)
            P, spline = ca.vertcat(P0, tau), self.value
        tail = s.value_weight * value_tail(spline, self.pitch, tau, e, self.solution.grid.extent, self.kappa)
        if s.terminal_weight:
            tail = tail + self._terminal_guess(e)
        return {"x": W, "p": P, "f": J + wt.gamma ** s.horizon * tail, "g": g}

    def tail_parameters(self, t: int) -> np.ndarray:
        """τ = (t + T) mod nt, the value slice at the end of the horizon (CEC's sub-step
        ``lag`` shifts the planned reference only), and the kernel's table id if it has one."""
        tau = float((t + self.settings.horizon) % self.scenario.period_steps)
        return np.array([tau] if self.kernel is None else [tau, float(self.kernel.id)])
