"""Automatic tuning of a controller's cost weights (and CEC's horizon and margin, the
hybrid's horizon and value weight) with
Ray Tune, replacing the original report's hand tuning.

Each trial builds the controller with sampled options, runs it on seeds 0..K−1 and
scores the mean of one metric (K ≤ 100: tuning sees seeds 0–99 only, so that reports on
seeds from 1000 are held out); a trial with an unsafe run (metrics.is_unsafe) is rejected.
The best options are written as a scenario TOML with a ``[controller.NAME]`` table, which
``trajtrack run --config`` reads.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from . import interrupts, validation as check
from .controllers import check_options, make_controller
from .cluster import connect
from .errors import ConfigError
from .fileio import atomic_write, dumps_toml
from .metrics import is_unsafe, unsafe_steps
from .progress import bar as progress_bar
from .report import jsonable
from .scenario import Scenario, Weights
from .simulate import SimResult, simulate
from .study import SUMMARY_METRICS, flatten

TUNABLE = ("cec", "gpi", "hybrid")
REJECTED = math.inf  # the score of a trial with an unsafe run
TUNING_SEEDS = 100   # tuning sees seeds 0–99 only; reports use held-out seeds from 1000


def search_space(controller: str) -> dict[str, Any]:
    """Ray Tune search space: Q and R diagonals and q (log-uniform), plus CEC's horizon and
    margin (m), or the hybrid's horizon and value weight."""
    from ray import tune

    space = {"Qx": tune.loguniform(0.5, 40.0), "Qy": tune.loguniform(0.5, 40.0), "q": tune.loguniform(0.05, 10.0),
             "Rv": tune.loguniform(0.003, 1.0), "Rw": tune.loguniform(0.003, 1.0)}
    if controller == "cec":
        space.update(horizon=tune.randint(5, 21), margin=tune.uniform(0.05, 0.25))
    if controller == "hybrid":
        space.update(horizon=tune.randint(3, 11), value_weight=tune.loguniform(0.3, 3.0))
    return space


def trial_options(config: dict[str, Any], scenario: Scenario) -> dict[str, Any]:
    """Controller options of one sampled configuration."""
    options: dict[str, Any] = {"weights": Weights(Q=(config["Qx"], config["Qy"]), q=config["q"],
                                                  R=(config["Rv"], config["Rw"]), gamma=scenario.weights.gamma,
                                                  heading_cost=scenario.weights.heading_cost)}
    for key in ("horizon", "margin", "value_weight"):
        if key in config:
            options[key] = int(config[key]) if key == "horizon" else float(config[key])
    return options


def score(runs: Sequence[SimResult], metric: str) -> tuple[float, float, int]:
    """(score, mean of ``metric``, unsafe steps) over runs; the score is REJECTED if any run
    is unsafe."""
    unsafe = sum(unsafe_steps(r.metrics) for r in runs)
    value = float(np.mean([flatten(r.metrics)[metric] for r in runs]))
    return (REJECTED if any(is_unsafe(r.metrics) for r in runs) else value), value, int(unsafe)


def evaluate(scenario: Scenario, controller: str, options: dict[str, Any], metric: str,
             seeds: int) -> tuple[float, float, int]:
    """Build the controller once and score it on seeds 0..seeds−1 (see :func:`score`)."""
    ctrl = make_controller(controller, scenario, **options)
    return score([simulate(scenario, ctrl, seed=s) for s in range(seeds)], metric)


def _trial(config: dict[str, Any], scenario: Scenario, controller: str, metric: str, seeds: int,
           base: dict[str, Any]) -> None:
    from ray import tune

    s, value, unsafe = evaluate(scenario, controller, {**base, **trial_options(config, scenario)}, metric, seeds)
    tune.report({"score": s, "value": value, "unsafe": unsafe})


@dataclass
class TuneResult:
    """The best options found, their mean metric, and every trial's config and score."""

    controller: str
    metric: str
    best_options: dict[str, Any]
    best_value: float
    trials: list[dict[str, Any]] = field(default_factory=list)

    def to_toml(self, scenario: Scenario) -> str:
        """The scenario with a ``[controller.NAME]`` table of the best options."""
        opts = jsonable(self.best_options)
        header = (f"# trajtrack tune --controller {self.controller} --metric {self.metric}: best mean "
                  f"{self.best_value:.4f} over {len(self.trials)} trials\n\n")
        return header + dumps_toml({**scenario.to_dict(), "controller": {self.controller: opts}})


def tune_controller(scenario: Scenario, controller: str = "cec", metric: str = "aligned.error_trans",
                    samples: int = 16, seeds: int = 3, seed: int = 0, options: dict[str, Any] | None = None,
                    address: str | None = None, progress: bool = True) -> TuneResult:
    """Search the cost weights of ``controller`` (and CEC's horizon and margin) with Ray Tune.

    ``samples`` trials drawn reproducibly from ``seed``, each scored on ``seeds`` noise
    seeds; lower ``metric`` (a summary metric such as "aligned.error_trans") is better.
    ``options`` are fixed controller options under the sampled ones. Every argument is
    checked before Ray starts. A SIGINT or SIGTERM is not Tune's to take (it would stop
    the trials and return what they had): it raises KeyboardInterrupt, as elsewhere.
    """
    if controller not in TUNABLE:
        raise ConfigError("--controller", f"tuning supports {', '.join(TUNABLE)}, got {check.shown(controller)}")
    if metric not in SUMMARY_METRICS:
        raise ConfigError("--metric", f"unknown metric {check.shown(metric)} "
                                      f"(choose from {', '.join(SUMMARY_METRICS)})")
    check.integer("--samples", samples, 1, check.MOST_RUNS)
    check.integer("--seed", seed, 0, check.MOST_SEED)
    if check.integer("--seeds", seeds) > TUNING_SEEDS:
        raise ConfigError("--seeds", f"tuning uses seeds 0–{TUNING_SEEDS - 1} only (seeds from 1000 are held out "
                                     f"for reports), got {seeds:,}")
    base = dict(options or {})
    if controller in ("gpi", "hybrid"):              # a GPI solve per trial's weights
        base.update(cache=False, progress=False)
    check_options(controller, base)
    connect(address)
    from ray import tune
    from ray.tune.search.basic_variant import BasicVariantGenerator

    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")  # quiet at verbose=0: our bar reports progress
    os.environ["TUNE_DISABLE_SIGINT_HANDLER"] = "1"   # read by fit()
    storage = tempfile.mkdtemp(prefix="trajtrack-tune-")
    callbacks = [_progress_callback(samples)] if progress else []
    try:
        tuner = tune.Tuner(
            tune.with_resources(tune.with_parameters(_trial, scenario=scenario, controller=controller,
                                                     metric=metric, seeds=seeds, base=base), {"cpu": 1}),
            param_space=search_space(controller),
            tune_config=tune.TuneConfig(metric="score", mode="min", num_samples=samples,
                                        search_alg=BasicVariantGenerator(random_state=seed)),
            run_config=tune.RunConfig(name="trajtrack-tune", storage_path=storage, verbose=0,
                                      callbacks=callbacks),
        )
        grid = tuner.fit()
        interrupts.check()                            # a signal Tune's loop caught and dropped
    finally:
        shutil.rmtree(storage, ignore_errors=True)
        for callback in callbacks:
            callback.close()
    trials = []
    for r in grid:
        if r.error is not None or "score" not in (r.metrics or {}):
            trials.append({"config": r.config, "score": REJECTED, "value": math.nan, "unsafe": -1,
                           "error": str(r.error).splitlines()[0] if r.error else "no result"})
        else:
            trials.append({"config": r.config, **{k: r.metrics[k] for k in ("score", "value", "unsafe")}})
    safe = [t for t in trials if math.isfinite(t["score"])]
    if not safe:
        raise ConfigError("--samples", f"none of the {samples} trials was safe; try more samples")
    best = min(safe, key=lambda t: t["score"])
    return TuneResult(controller, metric, {**(options or {}), **trial_options(best["config"], scenario)},
                      best["value"], trials)


def _progress_callback(total: int):
    """A ray.tune.Callback drawing a tqdm bar over finished trials, with the best score
    (and the phase marker "trial" as each trial starts, see :func:`interrupts.phase`)."""
    from ray import tune

    class Bar(tune.Callback):
        def setup(self, **info) -> None:  # not in __init__: Ray pickles callbacks before the run
            self.bar = progress_bar(total, "tune", "trial")
            self.best = math.inf

        def on_trial_start(self, iteration, trials, trial, **info):
            interrupts.phase("trial")

        def on_trial_result(self, iteration, trials, trial, result, **info):
            if math.isfinite(result["score"]) and result["score"] < self.best:
                self.best = result["score"]
                self.bar.set_postfix_str(f"best {self.best:.3f}")

        def on_trial_complete(self, iteration, trials, trial, **info):
            self.bar.update(1)

        def on_experiment_end(self, trials, **info):
            self.close()

        def close(self) -> None:
            """Close the bar, also when the search ends early (an interrupt)."""
            if getattr(self, "bar", None) is not None:
                self.bar.close()

    return Bar()


def write_best(result: TuneResult, scenario: Scenario, path: str | Path) -> Path:
    """Write the tuned scenario TOML atomically; returns the path."""
    return atomic_write(path, result.to_toml(scenario))
