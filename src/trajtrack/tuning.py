"""Automatic tuning of a controller's cost weights, and of the options its class declares
in ``tuning_space`` (CEC's horizon, the hybrid's horizon and value weight), with Ray Tune.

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
from .controllers import DEFAULT, REGISTRY, check_options, controller_class, make_controller, option_names
from .cluster import connect
from .errors import ConfigError
from .fileio import atomic_write, dumps_toml, jsonable
from .metrics import is_unsafe, unsafe_steps
from .progress import bar as progress_bar
from .records import lookup
from .scenario import Scenario, Weights
from .simulate import SimResult, simulate
from .study import SUMMARY_METRICS
from .validation import HELD_OUT, TUNING_SEEDS

REJECTED = math.inf  # the score of a trial with an unsafe run


WEIGHT_SPACE = {"Qx": ("loguniform", 0.5, 40.0), "Qy": ("loguniform", 0.5, 40.0), "q": ("loguniform", 0.05, 10.0),
                "Rv": ("loguniform", 0.003, 1.0), "Rw": ("loguniform", 0.003, 1.0)}   # the Q, R diagonals and q
RUNTIME_OPTIONS = ("cache", "progress")   # off in trials: each trial solves for its own weights, quietly


def tuning_space(controller: str, field: str = "--controller") -> dict[str, tuple[str, float, float]]:
    """The search of ``controller``: :data:`WEIGHT_SPACE` and its class's ``tuning_space``;
    ConfigError naming ``field`` where the class declares none."""
    own = controller_class(controller, field).tuning_space
    if own is None:
        tunable = [name for name, cls in REGISTRY.items() if cls.tuning_space is not None]
        raise ConfigError(field, f"{check.shown(controller)} declares no tuning space (tunable: {', '.join(tunable)})")
    names = option_names(controller, field)
    if names is not None and "weights" not in names:
        raise ConfigError(field, f"{check.shown(controller)} declares a tuning space but takes no weights option")
    return {**WEIGHT_SPACE, **own}


def search_space(space: dict[str, tuple[str, float, float]]) -> dict[str, Any]:
    """The Ray Tune search space of a :func:`tuning_space`."""
    from ray import tune

    return {key: getattr(tune, kind)(low, high) for key, (kind, low, high) in space.items()}


def trial_options(config: dict[str, Any], scenario: Scenario,
                  space: dict[str, tuple[str, float, float]]) -> dict[str, Any]:
    """Controller options of one configuration sampled from ``space``: the weights, and each
    other key of ``space`` as an option (an int where it is a randint)."""
    options: dict[str, Any] = {"weights": Weights(Q=(config["Qx"], config["Qy"]), q=config["q"],
                                                  R=(config["Rv"], config["Rw"]), gamma=scenario.weights.gamma,
                                                  heading_cost=scenario.weights.heading_cost)}
    for key, (kind, _, _) in space.items():
        if key not in WEIGHT_SPACE:
            options[key] = int(config[key]) if kind == "randint" else float(config[key])
    return options


def score(runs: Sequence[SimResult], metric: str) -> tuple[float, float, int]:
    """(score, mean of ``metric``, unsafe steps) over runs; the score is REJECTED if any run
    is unsafe."""
    unsafe = sum(unsafe_steps(r.metrics) for r in runs)
    value = float(np.mean([lookup(r.metrics, metric) for r in runs]))
    return (REJECTED if any(is_unsafe(r.metrics) for r in runs) else value), value, int(unsafe)


def evaluate(scenario: Scenario, controller: str, options: dict[str, Any], metric: str,
             seeds: int | range) -> tuple[float, float, int]:
    """Build the controller once and score it on ``seeds`` (a range, or n: 0..n−1; see :func:`score`)."""
    ctrl = make_controller(controller, scenario, **options)
    return score([simulate(scenario, ctrl, seed=s) for s in (range(seeds) if isinstance(seeds, int) else seeds)],
                 metric)


@dataclass(frozen=True)
class Scored:
    """A set-up scored on ``seeds`` (first, end): ``value`` the mean metric, ``unsafe`` its unsafe steps."""

    seeds: tuple[int, int]
    value: float
    unsafe: int


def _scored(scenario: Scenario, controller: str, options: dict[str, Any], metric: str, seeds: range) -> Scored:
    _, value, unsafe = evaluate(scenario, controller, options, metric, seeds)
    return Scored((seeds.start, seeds.stop), value, unsafe)


def _trial(config: dict[str, Any], scenario: Scenario, controller: str, metric: str, seeds: int,
           base: dict[str, Any], space: dict[str, tuple[str, float, float]]) -> None:
    from ray import tune

    s, value, unsafe = evaluate(scenario, controller, {**base, **trial_options(config, scenario, space)}, metric,
                                seeds)
    tune.report({"score": s, "value": value, "unsafe": unsafe})


@dataclass
class TuneResult:
    """The best options found, their mean metric, and every trial's config and score;
    ``best``: the best on the tuning seeds; ``baseline``: the controller's defaults (with
    the fixed options) on the same seeds; ``held_out``: the best and the defaults again on
    held-out seeds (from HELD_OUT)."""

    controller: str
    metric: str
    best_options: dict[str, Any]
    best_value: float
    trials: list[dict[str, Any]] = field(default_factory=list)
    best: Scored | None = None
    baseline: Scored | None = None
    held_out: dict[str, Scored] = field(default_factory=dict)

    def to_toml(self, scenario: Scenario) -> str:
        """The scenario with a ``[controller.NAME]`` table of the best options."""
        opts = jsonable(self.best_options)
        header = (f"# trajtrack tune --controller {self.controller} --metric {self.metric}: best mean "
                  f"{self.best_value:.4f} over {len(self.trials)} trials\n")
        header += "".join(f"# {line}\n" for line in self.lines()) + "\n"
        return header + dumps_toml({**scenario.to_dict(), "controller": {self.controller: opts}})

    def lines(self) -> list[str]:
        """The search's result against the defaults, a line each: tuning seeds, then held-out."""
        def row(what: str, r: Scored) -> str:
            return (f"{what:<18s} {self.metric} = {r.value:.4f} on seeds {r.seeds[0]}-{r.seeds[1] - 1}, "
                    f"unsafe steps {r.unsafe}")
        named = {"best": self.best, "defaults": self.baseline, **self.held_out}
        out = [row(name, r) for name, r in named.items() if r is not None]
        if self.best is not None and self.baseline is not None and self.baseline.value <= self.best.value:
            out.append("the defaults do at least as well on the tuning seeds: keep them, or search more (--samples)")
        return out


def tune_controller(scenario: Scenario, controller: str = DEFAULT, metric: str = "aligned.error_trans",
                    samples: int = 16, seeds: int = 3, seed: int = 0, options: dict[str, Any] | None = None,
                    address: str | None = None, progress: bool = True, held_out: int = 0) -> TuneResult:
    """Search the cost weights of ``controller`` and its :func:`tuning_space` with Ray Tune.

    ``samples`` trials drawn reproducibly from ``seed``, each scored on ``seeds`` noise
    seeds; lower ``metric`` (a summary metric such as "aligned.error_trans") is better.
    ``options`` are fixed controller options under the sampled ones. The defaults (with
    ``options``) are scored on the same seeds as the baseline, and, with ``held_out`` = K,
    the best and the defaults on the held-out seeds HELD_OUT..HELD_OUT+K−1. Every argument is
    checked before Ray starts. A SIGINT or SIGTERM is not Tune's to take (it would stop
    the trials and return what they had): it raises KeyboardInterrupt, as elsewhere.
    """
    space = tuning_space(controller)
    if metric not in SUMMARY_METRICS:
        raise ConfigError("--metric", f"unknown metric {check.shown(metric)} "
                                      f"(choose from {', '.join(SUMMARY_METRICS)})")
    check.integer("--samples", samples, 1, check.MOST_RUNS)
    check.integer("--seed", seed, 0, check.MOST_SEED)
    check.integer("--held-out", held_out, 0, check.MOST_RUNS)
    if check.integer("--seeds", seeds) > TUNING_SEEDS:
        raise ConfigError("--seeds", f"tuning uses seeds 0–{TUNING_SEEDS - 1} only (seeds from 1000 are held out "
                                     f"for reports), got {seeds:,}")
    base = dict(options or {})
    base.update({k: False for k in RUNTIME_OPTIONS if k in option_names(controller)})
    check_options(controller, base)
    connect(address)
    grid = _fit(_trainable(_trial, scenario=scenario, controller=controller, metric=metric, seeds=seeds, base=base,
                           space=space), search_space(space), samples, seed, progress)
    trials = [_trial_record(r) for r in grid]
    safe = [t for t in trials if math.isfinite(t["score"])]
    if not safe:
        raise ConfigError("--samples", f"none of the {samples} trials was safe; try more samples")
    best = min(safe, key=lambda t: t["score"])
    found = {**base, **trial_options(best["config"], scenario, space)}
    held = range(HELD_OUT, HELD_OUT + held_out)
    return TuneResult(controller, metric, {**(options or {}), **trial_options(best["config"], scenario, space)},
                      best["value"], trials, Scored((0, seeds), best["value"], best["unsafe"]),
                      _scored(scenario, controller, base, metric, range(seeds)),
                      {"best, held-out": _scored(scenario, controller, found, metric, held),
                       "defaults, held-out": _scored(scenario, controller, base, metric, held)} if held_out else {})


def _trainable(fn: Any, **parameters: Any) -> Any:
    """``fn`` as a Ray Tune trainable of one CPU with ``parameters`` bound."""
    from ray import tune

    return tune.with_resources(tune.with_parameters(fn, **parameters), {"cpu": 1})


def _fit(trainable: Any, param_space: dict[str, Any], samples: int, seed: int, progress: bool) -> Any:
    """Run ``samples`` trials of ``trainable`` drawn from ``param_space`` by ``seed``, in a
    temporary storage folder removed after; Tune's result grid."""
    from ray import tune
    from ray.tune.search.basic_variant import BasicVariantGenerator

    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")  # quiet at verbose=0: our bar reports progress
    os.environ["TUNE_DISABLE_SIGINT_HANDLER"] = "1"   # read by fit()
    storage = tempfile.mkdtemp(prefix="trajtrack-tune-")
    callbacks = [_progress_callback(samples)] if progress else []
    try:
        tuner = tune.Tuner(trainable, param_space=param_space,
                           tune_config=tune.TuneConfig(metric="score", mode="min", num_samples=samples,
                                                       search_alg=BasicVariantGenerator(random_state=seed)),
                           run_config=tune.RunConfig(name="trajtrack-tune", storage_path=storage, verbose=0,
                                                     callbacks=callbacks))
        grid = tuner.fit()
        interrupts.check()                            # a signal Tune's loop caught and dropped
    finally:
        shutil.rmtree(storage, ignore_errors=True)
        for callback in callbacks:
            callback.close()
    return grid


def _trial_record(result: Any) -> dict[str, Any]:
    """A finished Ray Tune trial as {config, score, value, unsafe} (and ``error`` when it
    failed or reported nothing: score REJECTED)."""
    if result.error is not None or "score" not in (result.metrics or {}):
        return {"config": result.config, "score": REJECTED, "value": math.nan, "unsafe": -1,
                "error": str(result.error).splitlines()[0] if result.error else "no result"}
    return {"config": result.config, **{k: result.metrics[k] for k in ("score", "value", "unsafe")}}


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
