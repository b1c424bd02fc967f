"""A benchmark suite: maps × controllers × noise seeds, resumable, and its leaderboard.

:func:`run_bench` runs each (map, controller) over the noise seeds as one
:class:`~trajtrack.study.Study` (in this process or on Ray), writes its runs to
``out/runs/`` (skipped when a file for the same scenario, controller, options and seeds is
there), each map's noise-free bound (:func:`trajtrack.bound.lower_bound`) to
``out/bounds/`` and each map as TOML to ``out/maps/``, and returns the
:class:`Leaderboard` (written as ``out/leaderboard.json`` and ``out/leaderboard.md``).
The per-step error of a run is ``aligned.error_trans / steps`` (m).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .bound import Bound, lower_bound
from .config import load_config
from .errors import ConfigError
from .fileio import atomic_write, jsonable, write_json
from .metrics import RunMetrics, unsafe_runs
from .plants import PLANTS
from .records import Record
from .report import environment, unsafe_cell
from .scenario import Scenario
from .scenarios import random_scenario
from .statistics import mean_ci, rate_ci, rate_upper
from .study import Study, compare_variants

SHIPPED = Path(__file__).resolve().parents[2] / "examples" / "scenarios"
WORST = 5  # worst maps listed per controller


@dataclass(frozen=True)
class BenchMap:
    """A map of the suite: its ``name``, ``scenario``, the controller ``options`` it runs
    with (controller name → options; empty: library defaults) and the ``config`` file that
    reproduces it with them (None: the map's TOML written to ``out/maps/``)."""

    name: str
    scenario: Scenario
    options: dict[str, dict[str, Any]] = field(default_factory=dict)
    config: str | None = None


def shipped_maps(folder: str | Path = SHIPPED, file_options: bool = False) -> list[BenchMap]:
    """The maps ``folder/*.toml`` whose plant needs no optional module (not MuJoCo's), named
    by file stem; their ``[controller.*]`` tables only with ``file_options``."""
    paths = sorted(Path(folder).glob("*.toml"))
    if not paths:
        raise ConfigError("--shipped", f"no scenario files in {folder}")
    maps = []
    for path in paths:
        scenario, options = load_config(path)
        if PLANTS[scenario.plant].requires is not None:
            continue
        maps.append(BenchMap(path.stem, scenario, options if file_options else {},
                             str(path) if file_options and options else None))
    return maps


def family_maps(count: int, map_seed: int = 0) -> list[BenchMap]:
    """``count`` maps of the scenario family, seeds map_seed..map_seed+count−1, named ``family-<seed>``."""
    return [BenchMap(f"family-{s}", random_scenario(s)) for s in range(map_seed, map_seed + count)]


@dataclass(frozen=True)
class ControllerRow(Record):
    """One controller over every map pooled: ``runs``, ``unsafe_runs`` with ``unsafe_rate``
    (estimate, Clopper–Pearson ``low``/``high``, one-sided 95 % ``upper``); ``per_step`` (m)
    the mean per-step error with its 95 % interval; ``bound_ratio`` that mean over the mean
    of the runs' map bounds (maps without a path left out); ``mean_stage_cost``;
    ``step_median_ms`` the median of the runs' median step times, ``step_p99_ms`` the 99th
    percentile of their p99s; ``build_time_s`` the longest build."""

    controller: str
    runs: int
    unsafe_runs: int
    unsafe_rate: dict[str, float]
    per_step: dict[str, float]
    bound_ratio: float
    mean_stage_cost: float
    step_median_ms: float
    step_p99_ms: float
    build_time_s: float


@dataclass(frozen=True)
class MapRow(Record):
    """One controller on one map: runs, unsafe runs, mean per-step error (m), the map's
    bound (m a step; inf: no path) and their ratio."""

    map: str
    controller: str
    runs: int
    unsafe_runs: int
    per_step: float
    bound: float
    bound_ratio: float


@dataclass(frozen=True)
class WorstMap(Record):
    """A map where ``controller`` is furthest above the bound, its worst ``seed`` and the
    ``command`` that reruns that run."""

    controller: str
    map: str
    bound_ratio: float
    seed: int
    command: str


@dataclass(frozen=True)
class Leaderboard(Record):
    """A suite's results: per controller pooled, per map × controller, the worst maps, the
    noise ``seeds``, the ``command`` that made it and the ``machine``."""

    controllers: tuple[ControllerRow, ...]
    maps: tuple[MapRow, ...]
    worst: tuple[WorstMap, ...]
    seeds: tuple[int, ...]
    command: str
    machine: str


def _digest(data: Any) -> str:
    return hashlib.sha256(json.dumps(jsonable(data), sort_keys=True).encode()).hexdigest()[:16]


def _safe(name: str) -> str:
    return re.sub(r"[^\w.-]", "_", name)


def _cell_path(out: Path, m: BenchMap, controller: str, seeds: Sequence[int]) -> Path:
    key = _digest({"scenario": m.scenario.to_dict(), "controller": controller,
                   "options": m.options.get(controller, {}), "seeds": list(seeds)})
    return out / "runs" / f"{_safe(m.name)}-{_safe(controller)}-{key}.json"


def _bound(out: Path, m: BenchMap) -> float:
    """The map's lower_bound per step (m), read from or written to ``out/bounds/``."""
    path = out / "bounds" / f"{_safe(m.name)}-{_digest(m.scenario.to_dict())}.json"
    if path.is_file():
        value = json.loads(path.read_text())["per_step"]
    else:
        b: Bound = lower_bound(m.scenario)
        value = b.per_step if b.feasible else None
        write_json(path, _finite(b.to_dict()))
    return math.inf if value is None else float(value)


def _run_cells(m: BenchMap, controllers: Sequence[str], seeds: list[int], out: Path, ray: bool,
               progress: bool) -> dict[str, list[RunMetrics]]:
    """Each controller's runs on map ``m``: read where written, else run (one Study of the
    missing controllers) and written."""
    paths = {c: _cell_path(out, m, c, seeds) for c in controllers}
    todo = [c for c in controllers if not paths[c].is_file()]
    if todo:
        study = Study(m.scenario, compare_variants(todo, m.options), seeds).run(progress=progress, use_ray=ray)
        for c in todo:
            write_json(paths[c], {"map": m.name, "controller": c, "options": jsonable(m.options.get(c, {})),
                                  "seeds": seeds, "runs": [r.metrics.to_dict() for r in study.results[c]]})
    return {c: [RunMetrics.from_dict(d) for d in json.loads(paths[c].read_text())["runs"]] for c in controllers}


def per_step(m: RunMetrics) -> float:
    """A run's mean per-step error: aligned.error_trans / steps (m)."""
    return m.aligned.error_trans / m.steps


def run_bench(maps: Sequence[BenchMap | tuple[str, Scenario]], controllers: Sequence[str], seeds: Sequence[int],
              out: str | Path, address: str | None = None, ray: bool = False, progress: bool = True,
              command: str = "trajtrack.bench.run_bench") -> Leaderboard:
    """Run every map × controller × seed (library defaults unless a BenchMap names
    options), resuming from ``out/runs/``; write and return the leaderboard."""
    maps = [m if isinstance(m, BenchMap) else BenchMap(*m) for m in maps]
    if not maps:
        raise ConfigError("--maps", "no maps: name at least one (the shipped maps or --maps K)")
    if len({m.name for m in maps}) < len(maps):
        raise ConfigError("maps", "map names must differ")
    compare_variants(controllers)
    out, seeds = Path(out), list(seeds)
    if ray:
        from .cluster import connect

        connect(address)
    runs, bounds, configs = {}, {}, {}
    for m in maps:
        runs[m.name] = _run_cells(m, controllers, seeds, out, ray, progress)
        bounds[m.name] = _bound(out, m)
        configs[m.name] = m.config or str(atomic_write(out / "maps" / f"{_safe(m.name)}.toml", m.scenario.to_toml()))
    board = leaderboard(runs, bounds, configs, seeds, command)
    write_json(out / "leaderboard.json", _finite(board.to_dict()))
    atomic_write(out / "leaderboard.md", markdown(board))
    return board


def _finite(value: Any) -> Any:
    """Plain data with inf and nan as None (JSON has neither)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    return [_finite(v) for v in value] if isinstance(value, list) else value


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else (math.inf if a > 0 else 1.0)


def _controller_row(c: str, runs: list[RunMetrics], bounds: list[float]) -> ControllerRow:
    e, b = np.array([per_step(r) for r in runs]), np.array(bounds)
    finite = np.isfinite(b)
    ratio = _ratio(float(e[finite].mean()), float(b[finite].mean())) if finite.any() else math.nan
    k, n = unsafe_runs(runs), len(runs)
    return ControllerRow(
        controller=c, runs=n, unsafe_runs=k, unsafe_rate={**rate_ci(k, n).to_dict(), "upper": rate_upper(k, n)},
        per_step=mean_ci(e).to_dict(), bound_ratio=ratio,
        mean_stage_cost=float(np.mean([r.mean_stage_cost for r in runs])),
        step_median_ms=float(np.median([r.step_time_ms.median for r in runs])),
        step_p99_ms=float(np.percentile([r.step_time_ms.p99 for r in runs], 99)),
        build_time_s=float(max(r.build_time_s for r in runs)))


def leaderboard(runs: dict[str, dict[str, list[RunMetrics]]], bounds: dict[str, float], configs: dict[str, str],
                seeds: list[int], command: str) -> Leaderboard:
    """The leaderboard of ``runs[map][controller]`` (one RunMetrics per seed), each map's
    bound (m a step) and the config file that reproduces it."""
    controllers = list(next(iter(runs.values())))
    rows, per_map, worst = [], [], []
    for c in controllers:
        pooled = [(r, bounds[name]) for name in runs for r in runs[name][c]]
        rows.append(_controller_row(c, [r for r, _ in pooled], [b for _, b in pooled]))
        mine = []
        for name in runs:
            e = float(np.mean([per_step(r) for r in runs[name][c]]))
            mine.append(MapRow(name, c, len(runs[name][c]), unsafe_runs(runs[name][c]), e, bounds[name],
                               _ratio(e, bounds[name])))
        per_map += mine
        for row in sorted(mine, key=lambda r: -r.bound_ratio)[:WORST]:
            seed = max(runs[row.map][c], key=per_step).seed
            worst.append(WorstMap(c, row.map, row.bound_ratio, seed,
                                  f"trajtrack run --controller {c} --config {configs[row.map]} --seed {seed}"))
    return Leaderboard(tuple(rows), tuple(per_map), tuple(worst), tuple(seeds), command, environment()["machine"])


def markdown(board: Leaderboard) -> str:
    """The leaderboard as Markdown: command and machine, then the pooled, per-map and worst-map tables."""
    lines = ["# Leaderboard", "", f"command: `{board.command}`  ", f"machine: {board.machine}  ",
             f"noise seeds: {board.seeds[0]}–{board.seeds[-1]} ({len(board.seeds)}), per-step error "
             "= aligned.error_trans / steps (m)", "",
             "| controller | unsafe runs [95 % CI], 95 % upper | per-step error m [95 % CI] | ratio to bound "
             "| mean stage cost | median step ms | p99 step ms | build s (max) |", "|" + " --- |" * 8]
    for r in board.controllers:
        p = r.per_step
        lines.append(f"| {r.controller} | {unsafe_cell(r)} | {p['estimate']:.4f} [{p['low']:.4f}, {p['high']:.4f}] "
                     f"| {r.bound_ratio:.3f} | {r.mean_stage_cost:.4f} | {r.step_median_ms:.3f} | {r.step_p99_ms:.2f} "
                     f"| {r.build_time_s:.2f} |")
    lines += ["", "## Per map", "", "| map | controller | unsafe runs | per-step error m | bound m | ratio |",
              "|" + " --- |" * 6]
    lines += [f"| {r.map} | {r.controller} | {r.unsafe_runs}/{r.runs} | {r.per_step:.4f} | {r.bound:.4f} "
              f"| {r.bound_ratio:.3f} |" for r in board.maps]
    lines += ["", f"## Worst maps (largest ratio to the bound, {WORST} per controller)", "",
              "| controller | map | ratio | reproduce (its worst seed) |", "|" + " --- |" * 4]
    lines += [f"| {w.controller} | {w.map} | {w.bound_ratio:.3f} | `{w.command}` |" for w in board.worst]
    return "\n".join(lines) + "\n"
