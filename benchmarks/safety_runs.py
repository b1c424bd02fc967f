"""Cached runs for the safety benchmark and the design study.

A *cell* is (controller, design, scenario, seed range); it is run in chunks of
``CHUNK`` seeds, each chunk stored as one .npz under ``benchmarks/cache/`` (git-ignored),
written atomically (trajtrack.fileio.atomic_write), so an interrupted benchmark resumes at
the first missing chunk and a finished one is read back instead of rerun. A chunk's file
name carries a hash of everything that determines its runs (controller, options,
scenario, the package's source), so a changed design never reads stale runs.

Per run it keeps the scalar metrics, and per step the controller's time (ms), the
predicted risk of the step taken (trajtrack.metrics.step_risk) and whether the sample
x_{t+1} was unsafe (for the calibration).
"""

from __future__ import annotations

import functools
import hashlib
import io
import json
import time
from pathlib import Path

import numpy as np

from trajtrack import Scenario, simulate
from trajtrack.controllers import make_controller
from trajtrack.controllers.base import Controller
from trajtrack.experiments import load_config
from trajtrack.fileio import atomic_write
from trajtrack.metrics import is_unsafe, step_risk
from trajtrack.problem import unsafe_positions
from trajtrack.statistics import mean_ci

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "benchmarks" / "cache"
CHUNK = 50
SCENARIOS = ("default", "circle", "waypoints", "cluttered", "figure8_discs")   # the default set
CHOICES = SCENARIOS + ("course2026", "corridor")   # also by name (their own results files: safety_<name>*.md)
SCALARS = ("unsafe", "collisions", "out_of_bounds", "path_collisions", "min_clearance", "aligned.error_trans",
           "official.error_trans", "mean_stage_cost", "retried", "fallback_plan", "fallback_safe")


@functools.lru_cache(maxsize=None)
def _config(name: str) -> tuple[Scenario, dict[str, dict]]:
    """The scenario ``name`` and its file's ``[controller.NAME]`` tables (load_config), read
    once per process (callers copy the tables, never change them)."""
    return load_config(None if name == "default" else ROOT / "examples" / "scenarios" / f"{name}.toml")


def load_scenario(name: str) -> Scenario:
    return _config(name)[0]


def file_options(name: str, controller: str, **options) -> dict:
    """``options`` over the scenario file's ``[controller.NAME]`` table: what ``trajtrack
    compare --config`` runs (only course2026.toml has such tables)."""
    return {**_config(name)[1].get(controller, {}), **options}


RUN_SOURCES = ("controllers/**/*.py", "shapes/*.py", "problem.py", "dynamics.py", "metrics.py", "simulate.py",
               "scenario.py", "references.py", "validation.py")


def _source_hash() -> str:
    """The source that determines a run (controllers, problem, metrics, simulator) and this
    file: a changed controller or metric never reads stale runs; editing reports does not
    invalidate them."""
    h = hashlib.sha256(Path(__file__).read_bytes())
    src = ROOT / "src" / "trajtrack"
    for f in sorted({f for pattern in RUN_SOURCES for f in src.glob(pattern)}):
        h.update(f.read_bytes())
    return h.hexdigest()


def _key(controller: str, options: dict, scenario: Scenario) -> str:
    doc = json.dumps([controller, repr(sorted(options.items())), scenario.to_dict(), _source_hash()],
                     sort_keys=True, default=str)
    return hashlib.sha256(doc.encode()).hexdigest()[:16]


class CPUTimed(Controller):
    """A controller that also records the process CPU time of each call (ms, ``cpu_ms``): on
    a shared machine the wall-clock step time also counts the time other jobs held the core."""

    def __init__(self, inner: Controller) -> None:
        super().__init__(inner.scenario, inner.weights)
        self.inner, self.name, self.statuses = inner, inner.name, inner.statuses
        self.build_time_s = inner.build_time_s
        self.cpu_ms: list[float] = []

    def report(self) -> dict:
        return self.inner.report()

    def reset(self) -> None:
        super().reset()
        self.inner.reset()
        self.cpu_ms = []

    def __call__(self, t: int, state: np.ndarray) -> np.ndarray:
        t0 = time.process_time()
        u = self.inner(t, state)
        self.cpu_ms.append(1e3 * (time.process_time() - t0))
        self.status = self.inner.status
        return u


def _record(sc: Scenario, result) -> tuple[list[float], np.ndarray, np.ndarray, np.ndarray]:
    m = result.metrics
    solver = m["solver"]
    row = [float(is_unsafe(m)), m["collisions"], m["out_of_bounds"], m["path_collisions"], m["min_clearance"],
           m["aligned"]["error_trans"], m["official"]["error_trans"], m["mean_stage_cost"],
           solver.get("retried", 0), solver.get("fallback_plan", 0), solver.get("fallback_safe", 0)]
    risk = step_risk(sc, result.states, result.controls)
    hit = unsafe_positions(sc, result.states[1:, :2])
    return row, 1e3 * np.asarray(result.step_time_s), risk, hit


def run_chunk(controller: str, options: dict, sc: Scenario, seeds: range, ctrl=None) -> dict[str, np.ndarray]:
    """Simulate the seeds; arrays: seeds, scalars (runs, SCALARS), and per step (runs, steps)
    ms (wall clock), cpu_ms (process CPU time), risk, hit."""
    timed = CPUTimed(ctrl or make_controller(controller, sc, **options))
    rows, ms, cpu, risk, hit = [], [], [], [], []
    for s in seeds:
        r, t, p, h = _record(sc, simulate(sc, timed, seed=s))
        rows.append(r), ms.append(t), cpu.append(timed.cpu_ms), risk.append(p), hit.append(h)
    return {"seeds": np.array(list(seeds)), "scalars": np.array(rows, dtype=float),
            "ms": np.array(ms, dtype=np.float32), "cpu_ms": np.array(cpu, dtype=np.float32),
            "risk": np.array(risk), "hit": np.array(hit)}


def cell(controller: str, design: str, options: dict, scenario: str, start: int, n: int,
         bar=None) -> dict[str, np.ndarray]:
    """All runs of a cell (``options`` over the scenario file's, :func:`file_options`), from
    the cache where present; ``bar`` (tqdm) advances per chunk."""
    sc = load_scenario(scenario)
    options = file_options(scenario, controller, **options)
    folder = CACHE / f"{controller}-{design}-{scenario}-{_key(controller, options, sc)}"
    parts, ctrl = [], None
    for lo in range(start, start + n, CHUNK):
        seeds = range(lo, min(lo + CHUNK, start + n))
        path = folder / f"{seeds.start}-{seeds.stop - 1}.npz"
        if path.exists():
            with np.load(path) as f:
                parts.append({k: f[k] for k in f.files})
        else:
            ctrl = ctrl or make_controller(controller, sc, **options)
            part = run_chunk(controller, options, sc, seeds, ctrl)
            buf = io.BytesIO()
            np.savez_compressed(buf, **part)
            atomic_write(path, buf.getvalue())
            parts.append(part)
        if bar is not None:
            bar.set_postfix_str(f"{controller} {design} {scenario} {seeds.stop - 1}")
            bar.update(len(seeds))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def column(data: dict[str, np.ndarray], name: str) -> np.ndarray:
    return data["scalars"][:, SCALARS.index(name)]


def aggregate(data: dict[str, np.ndarray]) -> dict[str, float]:
    """Plain summary of a cell (no intervals): counts, means, pooled step-time quantiles,
    predicted sample collisions per run (Σ_t p_t) against the observed."""
    unsafe_runs = int(column(data, "unsafe").sum())
    n = len(data["seeds"])
    return {"n": n, "unsafe": unsafe_runs,
            "unsafe_seeds": [int(s) for s, u in zip(data["seeds"], column(data, "unsafe")) if u],
            "path_collisions": int(column(data, "path_collisions").sum()),
            "sample": int(column(data, "collisions").sum() + column(data, "out_of_bounds").sum()),
            "min_clearance": float(column(data, "min_clearance").min()),
            "aligned": float(column(data, "aligned.error_trans").mean()),
            "official": float(column(data, "official.error_trans").mean()),
            "stage_cost": float(column(data, "mean_stage_cost").mean()),
            "median_ms": float(np.median(data["ms"])), "p99_ms": float(np.percentile(data["ms"], 99)),
            "cpu_median_ms": float(np.median(data["cpu_ms"])), "cpu_p99_ms": float(np.percentile(data["cpu_ms"], 99)),
            "retried": int(column(data, "retried").sum()), "fallback": int(column(data, "fallback_plan").sum()
                                                                           + column(data, "fallback_safe").sum()),
            "pred_per_run": float(data["risk"].sum() / n), "obs_per_run": float(data["hit"].sum() / n)}


def mean_cell(x: np.ndarray, d: int = 2) -> str:
    """A table cell: the mean of x with its 95 % bootstrap interval, ``d`` decimals."""
    ci = mean_ci(x)
    return f"{ci.estimate:.{d}f} [{ci.low:.{d}f}, {ci.high:.{d}f}]"
