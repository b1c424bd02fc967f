"""CEC's options as a value (:class:`CECSettings`), its default weights, and the check that
settings fit a scenario and this machine (docs/problem.md §4)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .. import validation as check
from ..errors import ConfigError
from ..scenario import Scenario, Weights
from .settings import Settings, auto_or, check_risk, check_weights

SOLVERS = ("fatrop", "ipopt")
OBSTACLE_FORMS = ("distance", "squared")
MAX_HORIZON = 200             # stages of the NLP (its build grows with T, a solve about as T)
MAX_ITER = 10_000             # iterations of one solve
MAX_CAP_STEPS = 10_000        # steps of uncorrected noise in a margin (beyond the horizon, no cap)
MAX_LAG = 1e6                 # steps (the reference period's most)
MAX_STAGE_SOLVES = 20_000_000  # steps × horizon of one run: about half an hour at 0.1 ms a stage
CAP_STEPS = 2                  # cap_steps "auto" off a route: the tube of two uncorrected steps


def default_weights(weights: Weights) -> Weights:
    """CEC's default weights: the scenario's with Q ×8, q ×¼ and R ×⅒ (γ and h kept)."""
    return dataclasses.replace(weights, Q=tuple(8.0 * v for v in weights.Q), q=0.25 * weights.q,
                               R=tuple(v / 10.0 for v in weights.R))


@dataclass(frozen=True)
class CECSettings(Settings):
    """CEC's options (units: steps, m, m/s). The "auto" ones are resolved for a scenario
    by :func:`~trajtrack.controllers.cec_design.resolve`."""

    controller = "cec"
    horizon: int = 10
    """T, the stages of the receding-horizon NLP."""
    solver: str = "fatrop"
    """The primary NLP solver: "fatrop" or "ipopt" (with MUMPS)."""
    weights: Weights | None = None
    """The cost weights optimised (None: :func:`default_weights` of the scenario's); reported costs always use the
    scenario's."""
    margin: float = 0.12
    """Clearance (m) kept from the discs and the workspace border when ``risk`` is None; no effect otherwise."""
    nose: float | str = "auto"
    """Distance (m) ahead of the robot of a second point kept clear of the discs (0: none); "auto": the reaction
    nose z(σ_n − σ_1), n the reaction steps, kept at the first-stage margin."""
    lag: float = 0.03
    """Plan along r(t + k − lag) (steps)."""
    max_iter: int = 15
    """The primary solver's iteration cap."""
    retry: bool = True
    """Retry a failed solve with the other solver."""
    retry_max_iter: int = 50
    """The retry's iteration cap."""
    terminal_weight: float = 5.0
    """w_T of the terminal cost γ^T·w_T·(p̃_Tᵀ Q p̃_T + q h(θ̃_T))."""
    obstacle_form: str = "distance"
    """Disc rows as "distance" (m) or "squared" (m²)."""
    restart: bool = False
    """Solve again from a neutral guess where a solution uses slack (the same solver, then the other warm ones), and
    keep the first that converges where its objective is lower and its largest slack no larger."""
    slack_weight: float = 1e4
    """ρ, the L1 weight of a slack on the path rows (the nose's: ρ/n, n the reaction steps)."""
    soft: bool = True
    """Slack on the path rows, one a stage for each point they read (centre, nose, midpoint):
    keeps the NLP feasible after noise pushed the robot into a margin."""
    rebuild_every_step: bool = False
    """Build the NLP again at every step (the original report's CEC, for benchmarks)."""
    risk: float | str | None = "auto"
    """ε, the per-step risk of each constraint: stage k keeps margin_base + z·σ_k, z = Φ⁻¹(1 − ε), σ_k the spread
    after min(k + 1, cap_steps) uncorrected steps; "auto": 1/(1000·steps); None: the fixed ``margin``."""
    cap_steps: int | str | None = "auto"
    """The most steps of uncorrected noise in a margin (0: no cap; None: the reaction steps; "auto": the reaction
    steps where CEC tracks a route, else 2)."""
    margin_base: float = 0.0
    """A clearance (m) added to the risk tube."""
    gap_cap: bool = True
    """Cap a disc's later margins so that the plan keeps half the free width of the narrowest gap the first step can
    pass."""
    midpoint: bool = True
    """Disc rows on each step's midpoint too."""
    risk_weight: float = 0.0
    """λ of the risk cost λ·Σ_k γ^k Σ_i Φ(−c_ik/σ_k) (0: none)."""
    slack_quad: float = 1.0
    """The weight of the slack's square (relative to ρ)."""
    nose_speed: float | str = "auto"
    """The nose is shortened as L·max(0, 1 − v/nose_speed) (m/s; 0: a fixed nose); "auto": z·σ_1/Δ for the reaction
    nose, else 0."""
    accept_clear: bool = True
    """Use a primary solve stopped at ``max_iter`` when its first step is clear (status "capped")."""
    resume: bool = True
    """Continue a primary solve stopped at ``max_iter`` once from where it stopped."""
    cold_max_iter: int = 300
    """The primary solver's iteration cap from a cold guess: at the first step and after a safe stop, and where both
    warm solves failed, before the previous plan (status "restarted"); at most ``max_iter``: none of these."""
    guard: float = 3.0
    """κ (0: off, else ≥ 1): where the noise-free chord of the plan's first step meets an obstacle or leaves the
    workspace and its risk bound exceeds max(ε, κ × the least over a grid of speeds), solve again with v_0 bounded
    to the speeds within it (status "guarded"); where the chord meets nothing but comes within the first-stage margin,
    only where those speeds are faster than v_0."""
    route: bool | str = "auto"
    """Track a free route (:mod:`~trajtrack.controllers.route`) instead of the reference: True always (failing
    without one); "auto" where a route exists and the reference crosses a gap the first-stage margin closes or a
    noisy rehearsal of the run is lost (:func:`~trajtrack.controllers.cec_design.strays`)."""
    route_speed: float | str = "auto"
    """The route's top speed (m/s); "auto": v_max − z·σ_1/Δ, at least v_min."""
    compiled: bool | str = "auto"
    """Solve on compiled code (:mod:`~trajtrack.controllers.compiled`); "auto": when a C compiler is found, not
    with ``rebuild_every_step``."""

    def idle(self) -> dict[str, str]:
        """Options that the others switch off: the fixed margin under a risk level, the
        risk tube's options without one, the retry's cap without retries, the slack's
        weights without slack, the nose's speed without a nose, the route's speed without a route."""
        off = {}
        if self.risk is not None:
            off["margin"] = f"risk = {self.risk!r} sets the margins (give risk = none for a fixed margin)"
        else:
            off.update(dict.fromkeys(("margin_base", "cap_steps"), "risk is none: the margin is the fixed margin"))
        if not self.retry:
            off["retry_max_iter"] = "retry is false"
        if not self.soft:
            off.update(dict.fromkeys(("slack_weight", "slack_quad"), "soft is false: the path rows have no slack"))
        if self.nose == 0:
            off["nose_speed"] = "nose is 0"
        if self.route is False:
            off["route_speed"] = "route is false"
        return off

    def __post_init__(self) -> None:
        check.set_fields(
            self, horizon=check.integer("horizon", self.horizon, 1, MAX_HORIZON),
            solver=check.one_of("solver", self.solver, SOLVERS),
            weights=check_weights(self.weights), risk=auto_or(self.risk, "risk", check_risk, none=True),
            nose=auto_or(self.nose, "nose", lambda f, v: check.length(f, v, zero=True)),
            nose_speed=auto_or(self.nose_speed, "nose_speed", check.non_negative),
            cap_steps=auto_or(self.cap_steps, "cap_steps", lambda f, v: check.integer(f, v, 0, MAX_CAP_STEPS),
                              none=True),
            route_speed=auto_or(self.route_speed, "route_speed", check.positive),
            margin=check.length("margin", self.margin, zero=True),
            margin_base=check.length("margin_base", self.margin_base, zero=True),
            lag=check.number("lag", self.lag, 0.0, MAX_LAG, what=f"a number of steps in [0, {MAX_LAG:g}]"),
            **{k: check.weight(k, getattr(self, k)) for k in ("terminal_weight", "risk_weight", "slack_quad")},
            guard=_guard_factor(self.guard), compiled=auto_or(self.compiled, "compiled", check.boolean),
            route=auto_or(self.route, "route", check.boolean),
            max_iter=check.integer("max_iter", self.max_iter, 1, MAX_ITER),
            retry_max_iter=check.integer("retry_max_iter", self.retry_max_iter, 1, MAX_ITER),
            cold_max_iter=check.integer("cold_max_iter", self.cold_max_iter, 0, MAX_ITER),
            obstacle_form=check.one_of("obstacle_form", self.obstacle_form, OBSTACLE_FORMS),
            slack_weight=check.number("slack_weight", self.slack_weight, 0.0, check.MOST_WEIGHT, low_open=True,
                                      what=f"a weight in (0, {check.MOST_WEIGHT:g}]"),
            **{k: check.boolean(k, getattr(self, k)) for k in ("retry", "restart", "soft", "rebuild_every_step",
                                                               "gap_cap", "midpoint", "accept_clear", "resume")})

    def fits(self, scenario: Scenario) -> None:
        """:func:`check_fits`."""
        check_fits(scenario, self)


def _guard_factor(value: float) -> float:
    """The guard's κ: 0 (off) or a number ≥ 1 (below 1 no speed could pass where the least
    risky is above ε)."""
    kappa = check.weight("guard", value)
    if 0.0 < kappa < 1.0:
        raise ConfigError("guard", f"must be 0 (off) or at least 1, got {kappa:g}")
    return kappa


def check_fits(scenario: Scenario, s: CECSettings) -> None:
    """The settings make sense for ``scenario``: a run within MAX_STAGE_SOLVES, a route
    speed within the speed limits, and a margin that leaves room inside the workspace."""
    if scenario.steps * s.horizon > MAX_STAGE_SOLVES:
        raise ConfigError("horizon", f"steps × horizon = {scenario.steps:,} × {s.horizon} exceeds "
                                     f"{MAX_STAGE_SOLVES:,} stage solves for one run")
    if s.route_speed != "auto" and not scenario.v_min <= s.route_speed <= scenario.v_max:
        raise ConfigError("route_speed", f"must be within the speed limits [{scenario.v_min:g}, "
                                         f"{scenario.v_max:g}] m/s, got {s.route_speed:g}")
    x0, x1, y0, y1 = scenario.workspace
    if 2 * s.margin >= min(x1 - x0, y1 - y0):
        raise ConfigError("margin", f"{s.margin:g} m from every wall leaves no room in the workspace "
                                    f"({x1 - x0:g} × {y1 - y0:g} m)")
