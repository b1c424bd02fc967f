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


def tuned_weights(weights: Weights) -> Weights:
    """The controller's default weights: the scenario's with Q ×8, q ×¼ and R ×⅒ (γ and h kept)."""
    return dataclasses.replace(weights, Q=tuple(8.0 * v for v in weights.Q), q=0.25 * weights.q,
                               R=tuple(v / 10.0 for v in weights.R))


@dataclass(frozen=True)
class CECSettings(Settings):
    """CEC's options (units: steps, m).

    ``horizon`` T; ``solver`` "fatrop" or "ipopt" (MUMPS); ``weights`` the controller's
    cost weights (None: :func:`tuned_weights` of the scenario's; reported costs always use
    the scenario's); ``margin`` kept from discs and the workspace border; ``nose`` the
    distance ahead of the robot of a second point kept clear of the discs (0 drops it);
    ``lag`` (steps) plans along r(t + k − lag); ``max_iter`` the primary solver's iteration
    cap; ``retry`` a failed solve with the other solver, capped at ``retry_max_iter`` (50
    bounds a failing step at about 35 ms of ipopt: no retry on the tuning seeds 0–99 of the
    example scenarios needed more than 43 iterations, and on course2026, where two steps in
    five do not converge in fatrop's 15 iterations, 300 made the p99 step 0.28 s against 68
    ms; benchmarks/results/cec.md);
    ``terminal_weight`` w_T; ``obstacle_form`` "distance" or "squared" disc rows;
    ``restart`` re-solve a slack-using solution from a neutral guess; ``slack_weight`` ρ;
    ``soft`` slack on the path rows; ``rebuild_every_step`` (as the original report did;
    for benchmarks).

    Noise-aware options (issue #9; :mod:`trajtrack.controllers.risk`): ``risk`` ε per step
    and constraint ("auto": 1/(1000·steps); None: the fixed ``margin``) gives stage k the
    margin ``margin_base`` + z·σ_k, z = Φ⁻¹(1 − ε), σ_k the spread after min(k + 1,
    ``cap_steps``) uncorrected steps (None: the reaction steps; 0: no cap; "auto": the
    reaction steps where CEC tracks a route, else ``CAP_STEPS``); ``gap_cap``
    keeps half the first step's free width in a disc's narrowest gap that the first step
    can pass; ``nose`` "auto" is
    the reaction nose L = z(σ_n − σ_1) (risk.reaction_nose, n the reaction steps; with the
    fixed margin z = margin/σ_1), its rows at the first-stage margin, shortened as
    L·max(0, 1 − v/``nose_speed``) ("auto": z·σ_1/Δ for the reaction nose, else 0: fixed);
    ``midpoint`` adds disc rows on the midpoint of each step; ``risk_weight`` λ adds
    λ·Σ_k γ^k Σ_i Φ(−c_ik/σ_k); ``slack_quad`` weighs the slack's square. A primary solve
    stopped at ``max_iter`` is used when its first step is clear (``accept_clear``, status
    "capped"), else, with ``resume``, continued once from where it stopped. ``guard`` κ (0:
    off, else ≥ 1): where the noise-free chord of the plan's first step meets a disc or
    leaves the workspace and its risk bound exceeds max(ε, κ × the least over a grid of
    speeds), the plan is solved again with v_0 bounded to the speeds within it (status
    "guarded"). ``route``: track a free route (:mod:`trajtrack.controllers.route`) instead of
    the reference ("auto": where the reference crosses a gap the first-stage margin closes
    and a route exists; True: always, failing without one); ``route_speed`` its top speed
    (m/s, "auto": v_max − z·σ_1/Δ, at least v_min). ``compiled``: solve on
    compiled code (:mod:`trajtrack.controllers.compiled`; "auto": when a C compiler is
    found, not with ``rebuild_every_step``).
    """

    controller = "cec"
    horizon: int = 10
    solver: str = "fatrop"
    weights: Weights | None = None
    margin: float = 0.12
    nose: float | str = "auto"
    lag: float = 0.03
    max_iter: int = 15
    retry: bool = True
    retry_max_iter: int = 50
    terminal_weight: float = 5.0
    obstacle_form: str = "distance"
    restart: bool = False
    slack_weight: float = 1e4
    soft: bool = True
    rebuild_every_step: bool = False
    risk: float | str | None = "auto"
    cap_steps: int | str | None = "auto"
    margin_base: float = 0.0
    gap_cap: bool = True
    midpoint: bool = True
    risk_weight: float = 0.0
    slack_quad: float = 1.0
    nose_speed: float | str = "auto"
    accept_clear: bool = True
    resume: bool = True
    guard: float = 3.0
    route: bool | str = "auto"
    route_speed: float | str = "auto"
    compiled: bool | str = "auto"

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
