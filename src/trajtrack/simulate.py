"""The closed loop: a controller drives the scenario's plant (the noisy Euler or exact
unicycle, or the MuJoCo robot) along the reference."""

from __future__ import annotations

import time
import warnings
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from . import interrupts
from . import validation as check
from .controllers.base import Controller, as_controller, check_scenario, control
from .metrics import RunMetrics, compute_metrics
from .plants import make_plant
from .problem import motion_noise
from .scenario import MAX_STEPS, Scenario


@dataclass(frozen=True)
class SimResult:
    """One run. N = number of steps.

    states (N+1, 3) x_0..x_N; refs (N+1, 3) r_0..r_N; controls (N, 2) the applied
    (clipped) controls; step_time_s (N,) controller time; iter_time_s (N,) controller
    plus one simulated step; status (N,) per-step controller status; clipped (N,) whether
    the controller's output lay outside U (or was not finite); non_finite (N,) whether it
    held a NaN or an infinity (the robot stopped instead); metrics: docs/problem.md §5
    (:class:`~trajtrack.metrics.RunMetrics`, read by attribute or as the dict of
    ``metrics.json``).
    """

    controller: str
    seed: int
    noise: bool
    states: np.ndarray
    refs: np.ndarray
    controls: np.ndarray
    step_time_s: np.ndarray
    iter_time_s: np.ndarray
    status: tuple[str, ...]
    clipped: np.ndarray
    non_finite: np.ndarray
    metrics: RunMetrics = field(repr=False)


def noise_sequence(scenario: Scenario, seed: int, steps: int) -> np.ndarray:
    """The motion noise w_0..w_{steps-1}, shape (steps, 3), drawn from ``seed``."""
    return motion_noise(check_scenario(scenario), _seed(seed), _steps(steps))


def simulate(scenario: Scenario, controller: Controller | Callable[[int, np.ndarray], Any], seed: int = 0,
             noise: bool = True, steps: int | None = None, progress: bool = False) -> SimResult:
    """Run ``controller`` (a Controller, or a plain function of (t, state)) in closed loop
    for ``steps`` (default: scenario.steps) steps.

    Noise is drawn from ``seed`` before the run, so every controller (and every plant)
    meets the same noise for the same seed. Each output must be two real numbers (v, ω)
    (else ConfigError naming the controller output, at the step it came); controls outside
    U are clipped and counted; a NaN or infinite one is replaced by a stop (v = ω = 0,
    clipped into U), counted in ``non_finite_controls`` (and ``clipped_controls``) and
    warned of once a run (RuntimeWarning). The plant is ``scenario.plant`` (ConfigError
    naming ``plant`` if MuJoCo is missing). Every argument is checked first (ConfigError
    naming it).
    """
    scenario = check_scenario(scenario)
    n = scenario.steps if steps is None else _steps(steps)
    seed = _seed(seed)
    noise, progress = check.boolean("noise", noise), check.boolean("progress", progress)
    ctrl = as_controller(controller, scenario)
    plant = make_plant(scenario)
    ctrl.reset()
    w = noise_sequence(scenario, seed, n) if noise else np.zeros((n, 3))
    states, controls, clipped, bad, step_time, iter_time, status = _loop(scenario, ctrl, plant, w, progress)
    if bad.any():
        warnings.warn(f"controller {ctrl.name!r} returned a non-finite control at {int(bad.sum())} of {n} steps "
                      f"(first at step {int(np.argmax(bad))}): the robot stopped there (v = 0, ω = 0); "
                      f"counted in metrics['non_finite_controls']", RuntimeWarning, stacklevel=2)
    refs = scenario.ref(np.arange(n + 1))
    counts = Counter(status)
    own, report = ctrl.own_weights, ctrl.report()
    metrics = compute_metrics(
        scenario, states, refs, controls, step_time, iter_time,
        controller=ctrl.name, seed=seed, noise=noise, build_time_s=float(ctrl.build_time_s),
        compiled=bool(report["compiled"]), compile_time_s=float(report.get("compile_time_s", 0.0)), clipped_controls=int(clipped.sum()), non_finite_controls=int(bad.sum()),
        # every declared status (zeros kept) first, then any other it reported
        solver={s: int(counts.get(s, 0)) for s in dict.fromkeys(ctrl.statuses + tuple(counts))},
        controller_weights=None if own is None else own.to_dict(), design=report.get("design"))
    return SimResult(ctrl.name, seed, noise, states, refs, controls, step_time, iter_time,
                     tuple(status), clipped, bad, metrics)


def _seed(seed: Any) -> int:
    return check.integer("seed", seed, 0, check.MOST_SEED)


def _steps(steps: Any) -> int:
    return check.integer("steps", steps, 1, MAX_STEPS)


def _loop(scenario: Scenario, ctrl: Controller, plant: Any, w: np.ndarray, progress: bool) -> tuple:
    """The closed loop over len(w) steps: states, controls, clipped, non-finite, step and
    iteration times, statuses."""
    n = len(w)
    lo, hi = scenario.u_min, scenario.u_max
    states = np.empty((n + 1, 3))
    states[0] = scenario.x0
    controls = np.empty((n, 2))
    clipped = np.zeros(n, dtype=bool)
    bad = np.zeros(n, dtype=bool)
    step_time = np.empty(n)
    iter_time = np.empty(n)
    status: list[str] = []
    with interrupts.catching_sigint(), _progress(n, ctrl.name, progress) as bar:
        for t in range(n):
            t0 = time.perf_counter()
            out = ctrl(t, states[t].copy())
            t1 = time.perf_counter()
            interrupts.check()  # a Ctrl-C the solver swallowed still ends the run
            u = control(out, f"controller output at step {t}")
            if not np.all(np.isfinite(u)):
                u = np.zeros(2)  # a broken output becomes a stop (then clipped into U), and is counted
                bad[t] = clipped[t] = True
            uc = np.clip(u, lo, hi)
            clipped[t] |= bool(np.any(uc != u))
            states[t + 1] = plant.step(uc, w[t])
            t2 = time.perf_counter()
            controls[t] = uc
            step_time[t] = t1 - t0
            iter_time[t] = t2 - t0
            status.append(str(ctrl.status))
            bar.update(1)
    return states, controls, clipped, bad, step_time, iter_time, status


def _progress(total: int, desc: str, enabled: bool):
    from .progress import bar

    return bar(total, desc, "step", enabled, leave=False)
