"""A benchmark suite: maps × controllers × noise seeds, resumable, and its leaderboard.

:func:`run_bench` runs each (map, controller) over the noise seeds as one
:class:`~trajtrack.distributed.Cell` (in this process or on Ray, where the builds of
several cells and the runs of those built run side by side), writes its runs to
``out/runs/`` (skipped when a file for the same scenario, controller, options and seeds is
there), each map's noise-free bound (:func:`trajtrack.bound.lower_bound`) to
``out/bounds/`` and each map as TOML to ``out/maps/``, and returns the
:class:`~trajtrack.leaderboard.Leaderboard` (written as ``out/leaderboard.json``,
``out/leaderboard.md`` and ``out/report.html``).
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

from .bound import Bound, lower_bound
from .config import load_config
from .controllers import controller_class
from .distributed import Cell, run_cells
from .errors import ConfigError
from .fileio import atomic_write, json_nulls, jsonable, write_json
from .leaderboard import Leaderboard, leaderboard, markdown, write_report
from .metrics import RunMetrics
from .plants import PLANTS
from .scenario import Scenario
from .scenarios import random_scenario
from .simulate import SimResult
from .study import compare_variants

SHIPPED = Path(__file__).resolve().parents[2] / "examples" / "scenarios"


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
        write_json(path, json_nulls(b.to_dict()))
    return math.inf if value is None else float(value)


def _run_cells(maps: Sequence[BenchMap], controllers: Sequence[str], seeds: list[int], out: Path, ray: bool,
               progress: bool) -> dict[str, dict[str, list[RunMetrics]]]:
    """Each map's runs of each controller (map name → controller → runs): read where
    written, else run (all missing cells in one :func:`~trajtrack.distributed.run_cells`)
    and written as each cell finishes."""
    paths = {(m.name, c): _cell_path(out, m, c, seeds) for m in maps for c in controllers}
    todo = [(m, v) for m in maps for v in compare_variants(controllers, m.options) if not paths[m.name, v.name].is_file()]

    def write(i: int, runs: list[SimResult]) -> None:
        m, v = todo[i]
        write_json(paths[m.name, v.name], {"map": m.name, "controller": v.name, "options": jsonable(v.options),
                                           "seeds": seeds, "runs": [r.metrics.to_dict() for r in runs]})

    cells = [Cell(f"{m.name} {v.name}", m.scenario, controller_class(v.controller), v.options, seeds) for m, v in todo]
    run_cells(cells, use_ray=ray, progress=progress, on_cell=write)
    return {m.name: {c: [RunMetrics.from_dict(d) for d in json.loads(paths[m.name, c].read_text())["runs"]]
                     for c in controllers} for m in maps}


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
    runs, bounds, configs = _run_cells(maps, controllers, seeds, out, ray, progress), {}, {}
    for m in maps:
        bounds[m.name] = _bound(out, m)
        configs[m.name] = m.config or str(atomic_write(out / "maps" / f"{_safe(m.name)}.toml", m.scenario.to_toml()))
    board = leaderboard(runs, bounds, configs, seeds, command)
    write_json(out / "leaderboard.json", json_nulls(board.to_dict()))
    atomic_write(out / "leaderboard.md", markdown(board))
    write_report(board, out / "report.html")
    return board


