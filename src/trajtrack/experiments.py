"""What the command line does, as functions: one run, a comparison of controllers over
seeds, a sweep of variants from a file. The pieces live by job: :mod:`trajtrack.config`
(reading files), :mod:`trajtrack.study` (running and summarising), :mod:`trajtrack.report`
(writing results and figures)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from .config import load_config, load_sweep
from .controllers import REGISTRY, make_controller
from .report import summary_table, write_run, write_study
from .scenario import Scenario
from .simulate import SimResult, simulate
from .study import SUMMARY_METRICS, Study, Variant, check_seeds, compare_variants, flatten, summarize


def run(scenario: Scenario, controller: str, seed: int = 0, noise: bool = True,
        options: dict[str, Any] | None = None, progress: bool = False) -> SimResult:
    """Build the registered controller ``controller`` with ``options`` and simulate one run."""
    ctrl = make_controller(controller, scenario, **(options or {}))
    return simulate(scenario, ctrl, seed=seed, noise=noise, progress=progress)


def compare_study(scenario: Scenario, controllers: Sequence[str] | None = None,
                  seeds: int = 20, options: dict[str, dict[str, Any]] | None = None, noise: bool = True,
                  seed_start: int = 0) -> Study:
    """The study :func:`compare` runs, its arguments checked, not yet run."""
    seed_list = check_seeds(seeds, "--seeds", seed_start)
    names = list(REGISTRY) if controllers is None else controllers
    return Study(scenario, compare_variants(names, options), seed_list, noise=noise)


def compare(scenario: Scenario, controllers: Sequence[str] | None = None, seeds: int = 20,
            options: dict[str, dict[str, Any]] | None = None, noise: bool = True,
            progress: bool = True, use_ray: bool = False, seed_start: int = 0) -> Study:
    """Run each controller (default: every registered one; its default options, or
    ``options[name]``) over seeds seed_start..seed_start+seeds−1 (held-out seeds: 1000 on;
    the defaults were tuned on 0–99)."""
    study = compare_study(scenario, controllers, seeds, options, noise, seed_start)
    return study.run(progress=progress, use_ray=use_ray)


def sweep_study(path: str | Path, seeds: int | None = None, scenario: Scenario | None = None,
                defaults: dict[str, dict[str, Any]] | None = None, seed_start: int = 0) -> Study:
    """The study :func:`sweep` runs, its file read and checked, not yet run."""
    base, variants, settings = load_sweep(path, scenario, defaults)
    seed_list = check_seeds(seeds if seeds is not None else settings.get("seeds", 5), "seeds", seed_start)
    return Study(base, variants, seed_list, kind="sweep")


def sweep(path: str | Path, seeds: int | None = None, scenario: Scenario | None = None,
          defaults: dict[str, dict[str, Any]] | None = None, progress: bool = True,
          use_ray: bool = False, seed_start: int = 0) -> Study:
    """Run the variants of a sweep file over seeds seed_start..seed_start+seeds−1 (seeds:
    default the file's, else 5)."""
    return sweep_study(path, seeds, scenario, defaults, seed_start).run(progress=progress, use_ray=use_ray)


__all__ = ["SUMMARY_METRICS", "Study", "Variant", "compare", "compare_study", "flatten", "load_config", "load_sweep",
           "run", "summarize", "summary_table", "sweep", "sweep_study", "write_run", "write_study"]
