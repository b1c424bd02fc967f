"""Running controllers over seeds and variants, summarising and writing reports.

A :class:`Variant` is a named (controller, options, scenario) triple; a :class:`Study`
runs each variant over the same noise seeds. ``compare`` makes one variant per
controller, ``load_sweep`` reads variants from a TOML file. ``Study.write`` produces
results.json, report.md and the figures.
"""

from __future__ import annotations

import dataclasses
import math
import os
import platform
import sys
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Sequence

import matplotlib.pyplot as plt
import numpy as np

from . import plots
from .controllers import REGISTRY, make_controller
from .errors import ConfigError
from .fileio import atomic_write, write_json
from .scenario import Scenario, Weights, as_table, read_toml
from .simulate import SimResult, simulate

# Metrics summarised per variant, as dotted paths into SimResult.metrics.
SUMMARY_METRICS = (
    "official.error_trans", "official.error_rot", "official.avg_iter_ms",
    "aligned.error_trans", "aligned.error_rot", "cost", "mean_stage_cost",
    "collisions", "out_of_bounds", "clipped_controls",
    "step_time_ms.median", "step_time_ms.p99", "step_time_ms.max", "build_time_s",
)


def controller_options(raw: dict[str, Any], scenario: Scenario, where: str) -> dict[str, Any]:
    """Controller keyword options from a TOML table; a ``weights`` table becomes a Weights
    over the scenario's. ``where`` names the table in errors."""
    options = dict(as_table(where, raw))
    if "weights" in options:
        wd = as_table(f"{where}.weights", options["weights"])
        unknown = sorted(set(wd) - {f.name for f in dataclasses.fields(Weights)})
        if unknown:
            raise ConfigError(f"{where}.weights.{unknown[0]}", "unknown key (allowed: Q, q, R, gamma, heading_cost)")
        options["weights"] = dataclasses.replace(scenario.weights, **wd)
    return options


def load_config(path: str | Path | None) -> tuple[Scenario, dict[str, dict[str, Any]]]:
    """A scenario file and its optional ``[controller.NAME]`` tables of controller options
    (what ``trajtrack tune`` writes). No path: the default scenario, no options."""
    if path is None:
        return Scenario.default(), {}
    data = read_toml(path)
    tables = as_table("controller", data.pop("controller", {}))
    scenario = Scenario.from_dict(data)
    options = {}
    for name, raw in tables.items():
        if name not in REGISTRY:
            raise ConfigError(f"controller.{name}", f"unknown controller (choose from {', '.join(REGISTRY)})")
        options[name] = controller_options(raw, scenario, f"controller.{name}")
    return scenario, options


def run(scenario: Scenario, controller: str, seed: int = 0, noise: bool = True,
        options: dict[str, Any] | None = None, progress: bool = False) -> SimResult:
    """Build the registered controller ``controller`` with ``options`` and simulate one run."""
    ctrl = make_controller(controller, scenario, **(options or {}))
    return simulate(scenario, ctrl, seed=seed, noise=noise, progress=progress)


def write_run(scenario: Scenario, result: SimResult, out: str | Path, gif: bool = False,
              options: dict[str, Any] | None = None) -> list[Path]:
    """Write metrics.json, trajectory.png, errors.png (and run.gif) into ``out``; returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc = {**result.metrics, "options": _jsonable(options or {}), "scenario": scenario.to_dict()}
    paths = [write_json(out / "metrics.json", doc)]
    for name, fig in (("trajectory.png", plots.plot_trajectory(scenario, result)),
                      ("errors.png", plots.plot_errors(scenario, result))):
        paths.append(_savefig(fig, out / name))
    if gif:
        paths.append(plots.save_gif(scenario, result, out / "run.gif"))
    return paths


@dataclass(frozen=True)
class Variant:
    """A named controller set-up: registry ``controller`` name, keyword ``options``, scenario."""

    name: str
    controller: str
    scenario: Scenario
    options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.name:
            raise ConfigError("variant.name", "must be a non-empty string")
        if self.controller not in REGISTRY:
            raise ConfigError(f"variant {self.name!r}.controller",
                              f"unknown controller {self.controller!r} (choose from {', '.join(REGISTRY)})")

    def build(self):
        """The controller, built once (solver set-up or GPI solve happen here)."""
        return make_controller(self.controller, self.scenario, **self.options)


def flatten(metrics: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested metrics as {"official.error_trans": ..., ...}."""
    out: dict[str, Any] = {}
    for k, v in metrics.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def summarize(results: Sequence[SimResult]) -> dict[str, Any]:
    """Mean, std, min and max of each summary metric over runs; collision-free runs of N."""
    flat = [flatten(r.metrics) for r in results]
    stats: dict[str, Any] = {}
    for key in SUMMARY_METRICS:
        x = np.array([f[key] for f in flat], dtype=float)
        stats[key] = {"mean": float(x.mean()), "std": float(x.std()), "min": float(x.min()), "max": float(x.max())}
    safe = sum(1 for f in flat if f["collisions"] == 0 and f["out_of_bounds"] == 0)
    solver: dict[str, int] = {}
    for r in results:
        for k, v in r.metrics["solver"].items():
            solver[k] = solver.get(k, 0) + v
    return {"runs": len(results), "collision_free": safe, "solver": solver, "metrics": stats}


@dataclass
class Study:
    """Variants run over the same seeds; ``results[name]`` holds one SimResult per seed."""

    scenario: Scenario
    variants: list[Variant]
    seeds: list[int]
    noise: bool = True
    kind: str = "compare"
    results: dict[str, list[SimResult]] = field(default_factory=dict)

    def run(self, progress: bool = True, use_ray: bool = False) -> "Study":
        """Build each variant's controller once, then simulate it for every seed: in this
        process, or with ``use_ray`` as one Ray task per (variant, seed), the built
        controllers shared through the object store (see trajtrack.distributed)."""
        bar = _bar(len(self.variants) * len(self.seeds), "runs") if progress else None
        built = {}
        for v in self.variants:
            if bar is not None:
                bar.set_postfix_str(f"{v.name}: building")
            built[v.name] = v.build()
        jobs = [(v.scenario, built[v.name], seed, self.noise) for v in self.variants for seed in self.seeds]

        def done(i: int, result: SimResult) -> None:
            if bar is not None:
                bar.set_postfix_str(f"{self.variants[i // len(self.seeds)].name} seed {result.seed}")
                bar.update(1)

        if use_ray:
            from .distributed import simulate_many

            results = simulate_many(jobs, on_done=done)
        else:
            results = []
            for i, (scenario, ctrl, seed, noise) in enumerate(jobs):
                results.append(simulate(scenario, ctrl, seed=seed, noise=noise))
                done(i, results[-1])
        if bar is not None:
            bar.close()
        n = len(self.seeds)
        self.results = {v.name: results[k * n:(k + 1) * n] for k, v in enumerate(self.variants)}
        return self

    def scenario_of(self, name: str) -> Scenario:
        """The scenario of the variant called ``name``."""
        return next(v.scenario for v in self.variants if v.name == name)

    def summary(self) -> dict[str, dict[str, Any]]:
        return {name: summarize(runs) for name, runs in self.results.items()}

    def table(self) -> str:
        """The summary as a Markdown table (means ± std over seeds)."""
        return summary_table(self.summary())

    def write(self, out: str | Path) -> list[Path]:
        """Write results.json, report.md and the figures into ``out``; returns the paths."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        summary = self.summary()
        doc = {
            "kind": self.kind, "seeds": self.seeds, "noise": self.noise,
            "variants": [{"name": v.name, "controller": v.controller, "options": _jsonable(v.options)}
                         for v in self.variants],
            "summary": summary,
            "runs": {name: [r.metrics for r in runs] for name, runs in self.results.items()},
            "scenario": self.scenario.to_dict(),
            "environment": environment(),
        }
        paths = [write_json(out / "results.json", doc)]
        figures = {"trajectories.png": self.plot_trajectories(), "errors.png": self.plot_errors(),
                   "timing.png": self.plot_timing()}
        if self.kind == "sweep":
            figures["sweep.png"] = self.plot_sweep()
        paths += [_savefig(fig, out / name) for name, fig in figures.items()]
        paths.append(atomic_write(out / "report.md", self.report(list(figures))))
        return paths

    # ------------------------------------------------------------------ figures
    def plot_trajectories(self) -> plt.Figure:
        """Every variant's path for the first seed on one workspace."""
        first = [runs[0] for runs in self.results.values()]
        return plots.plot_trajectory(self.scenario, first, title=f"trajectories, seed {self.seeds[0]}",
                                     labels=list(self.results))

    def plot_errors(self) -> plt.Figure:
        """Position and heading error against time: median and 10–90 % band over seeds."""
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
        for name, runs in self.results.items():
            errs = [plots.tracking_errors(self.scenario, r) for r in runs]
            t = errs[0][0]
            for ax, k in ((a1, 1), (a2, 2)):
                e = np.array([x[k] for x in errs])
                (line,) = ax.plot(t, np.median(e, axis=0), lw=1.2, label=name)
                ax.fill_between(t, np.percentile(e, 10, axis=0), np.percentile(e, 90, axis=0),
                                color=line.get_color(), alpha=0.2, lw=0)
        a1.set_ylabel("‖p − r‖ [m]")
        a2.set_ylabel("|θ − α| [rad]")
        a2.set_xlabel("time [s]")
        for ax in (a1, a2):
            ax.grid(alpha=0.3)
        a1.legend(fontsize=8)
        fig.suptitle(f"tracking errors: median and 10–90 % over {len(self.seeds)} seeds", fontsize=10)
        fig.tight_layout()
        return fig

    def plot_timing(self) -> plt.Figure:
        """Distribution of the controller's own step time per variant, log scale."""
        fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(self.results) + 2), 4))
        data = [np.concatenate([1e3 * r.step_time_s for r in runs]) for runs in self.results.values()]
        ax.boxplot([np.maximum(d, 1e-4) for d in data], whis=(1, 99), showfliers=True,
                   flierprops={"markersize": 2, "alpha": 0.4})
        ax.set_xticks(range(1, len(data) + 1), list(self.results), rotation=15, fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("controller time per step [ms]")
        ax.set_title("step time (box: quartiles, whiskers: 1–99 %)", fontsize=10)
        ax.grid(alpha=0.3, axis="y", which="both")
        fig.tight_layout()
        return fig

    def plot_sweep(self) -> plt.Figure:
        """One trajectory panel per variant (first seed), titled with its errors."""
        n = len(self.results)
        cols = min(n, 4)
        rows = math.ceil(n / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.8 * rows), squeeze=False)
        for ax, (name, runs) in zip(axes.flat, self.results.items()):
            r = runs[0]
            plots.draw_scene(ax, self.scenario_of(name), paths=[r.states])
            plots.draw_path(ax, r)
            s = summarize(runs)["metrics"]
            ax.set_title(f"{name}\naligned {s['aligned.error_trans']['mean']:.1f}, official "
                         f"{s['official.error_trans']['mean']:.1f}, coll. {s['collisions']['mean']:.1f}",
                         fontsize=8)
            ax.set_xlabel("")
            ax.set_ylabel("")
        for ax in list(axes.flat)[n:]:
            ax.set_visible(False)
        fig.tight_layout()
        return fig

    # ------------------------------------------------------------------ report
    def report(self, figures: Iterable[str]) -> str:
        """report.md: the table, the figures and the set-up needed to repeat the run."""
        env = environment()
        lines = [f"# trajtrack {self.kind}", "",
                 f"{len(self.variants)} variant(s) × {len(self.seeds)} seed(s) "
                 f"({self.seeds[0]}–{self.seeds[-1]}), noise {'on' if self.noise else 'off'}, "
                 f"{self.scenario.steps} steps of {self.scenario.dt} s.", "",
                 "## Summary (mean ± std over seeds)", "", self.table(), ""]
        lines += [f"![{f}]({f})" for f in figures] + [""]
        lines += ["## Set-up", "", "| variant | controller | options |", "| --- | --- | --- |"]
        lines += [f"| {v.name} | {v.controller} | `{_jsonable(v.options)}` |" for v in self.variants]
        lines += ["", "Environment: " + ", ".join(f"{k} {v}" for k, v in env.items()), "",
                  "Scenario:", "", "```toml", self.scenario.to_toml().rstrip(), "```", ""]
        return "\n".join(lines)


def summary_table(summary: dict[str, dict[str, Any]]) -> str:
    """Markdown table of the main metrics, one row per variant."""
    cols = [("aligned.error_trans", "aligned err", 1), ("official.error_trans", "official err", 1),
            ("aligned.error_rot", "heading err", 1), ("mean_stage_cost", "mean stage cost", 2),
            ("cost", "cost J", 1), ("step_time_ms.median", "median ms", 3), ("step_time_ms.p99", "p99 ms", 3),
            ("build_time_s", "build s", 2)]
    head = "| variant | " + " | ".join(c[1] for c in cols) + " | safe runs | status |"
    rows = [head, "|" + " --- |" * (len(cols) + 3)]
    for name, s in summary.items():
        cells = [f"{s['metrics'][k]['mean']:.{d}f} ± {s['metrics'][k]['std']:.{d}f}" if k not in
                 ("step_time_ms.median", "step_time_ms.p99", "build_time_s") else f"{s['metrics'][k]['mean']:.{d}f}"
                 for k, _, d in cols]
        status = ", ".join(f"{k} {v}" for k, v in s["solver"].items() if v)
        rows.append(f"| {name} | " + " | ".join(cells) + f" | {s['collision_free']}/{s['runs']} | {status} |")
    return "\n".join(rows)


def compare(scenario: Scenario, controllers: Sequence[str] = ("simple", "cec", "gpi"), seeds: int = 20,
            options: dict[str, dict[str, Any]] | None = None, noise: bool = True,
            progress: bool = True, use_ray: bool = False) -> Study:
    """Run each controller (default options, or ``options[name]``) over seeds 0..seeds−1."""
    if seeds < 1:
        raise ConfigError("--seeds", f"must be a positive integer, got {seeds}")
    unknown = [c for c in controllers if c not in REGISTRY]
    if unknown or not controllers:
        raise ConfigError("--controllers", f"unknown controller {unknown[0]!r} (choose from {', '.join(REGISTRY)})"
                          if unknown else "name at least one controller")
    variants = [Variant(c, c, scenario, dict((options or {}).get(c, {}))) for c in controllers]
    return Study(scenario, variants, list(range(seeds)), noise=noise).run(progress=progress, use_ray=use_ray)


def load_sweep(path: str | Path, scenario: Scenario | None = None,
               defaults: dict[str, dict[str, Any]] | None = None) -> tuple[list[Variant], dict[str, Any]]:
    """Read a sweep file: top-level ``controller`` and ``options`` for all variants, and
    ``[[variant]]`` tables with ``name`` and optional ``controller``, ``options`` (controller
    keyword options) and ``weights`` (the controller's cost weights, over the scenario's).

    ``defaults[controller]`` (e.g. from :func:`load_config`) go under each variant's options.
    Returns the variants and the file's other settings (``seeds``, ``description``).
    """
    data = read_toml(path)
    base = scenario or Scenario.default()
    if "scenario" in data:
        base = Scenario.from_dict(as_table("scenario", data.pop("scenario")), base)
    controller = data.pop("controller", None)
    common = as_table("options", data.pop("options", {}))
    raw = data.pop("variant", None)
    if not isinstance(raw, list) or not raw:
        raise ConfigError("variant", "a sweep needs at least one [[variant]] table")
    settings = {k: data.pop(k) for k in ("seeds", "description") if k in data}
    if data:
        raise ConfigError(sorted(data)[0], "unknown key (allowed: controller, options, scenario, seeds, description, variant)")
    variants = []
    for i, item in enumerate(raw):
        item = dict(as_table(f"variant[{i}]", item))
        name = item.pop("name", None)
        if not isinstance(name, str) or not name:
            raise ConfigError(f"variant[{i}].name", "each variant needs a name")
        ctrl = item.pop("controller", controller)
        if ctrl is None:
            raise ConfigError(f"variant[{i}].controller", "no controller given (set controller at the top or per variant)")
        options = {**common, **as_table(f"variant[{i}].options", item.pop("options", {}))}
        if "weights" in item:
            options["weights"] = item.pop("weights")
        options = {**(defaults or {}).get(ctrl, {}), **controller_options(options, base, f"variant[{i}]")}
        if item:
            raise ConfigError(f"variant[{i}].{sorted(item)[0]}", "unknown key (allowed: name, controller, options, weights)")
        variants.append(Variant(name, ctrl, base, options))
    names = [v.name for v in variants]
    if len(set(names)) != len(names):
        raise ConfigError("variant.name", "variant names must be unique")
    return variants, settings


def sweep(path: str | Path, seeds: int | None = None, scenario: Scenario | None = None,
          defaults: dict[str, dict[str, Any]] | None = None, progress: bool = True,
          use_ray: bool = False) -> Study:
    """Run the variants of a sweep file over seeds 0..seeds−1 (default: the file's, else 5)."""
    variants, settings = load_sweep(path, scenario, defaults)
    n = int(seeds if seeds is not None else settings.get("seeds", 5))
    if n < 1:
        raise ConfigError("seeds", f"must be a positive integer, got {n}")
    return Study(variants[0].scenario, variants, list(range(n)), kind="sweep").run(progress=progress, use_ray=use_ray)


def environment() -> dict[str, str]:
    """Versions and machine, so that a report can be repeated."""
    env = {"trajtrack": _version("trajtrack"), "python": platform.python_version()}
    for pkg in ("numpy", "casadi", "numba", "ray"):
        v = _version(pkg)
        if v != "absent":
            env[pkg] = v
    env["machine"] = f"{platform.machine()} {platform.system()}, {os.cpu_count()} cores"
    return env


def _version(pkg: str) -> str:
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:
        return "absent"


def _jsonable(value: Any) -> Any:
    """Options as JSON: dataclasses (e.g. Weights) become dicts, other objects their repr."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return value.to_dict() if hasattr(value, "to_dict") else dataclasses.asdict(value)
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)


def _savefig(fig: plt.Figure, path: Path) -> Path:
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _bar(total: int, desc: str):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="run", file=sys.stderr)
