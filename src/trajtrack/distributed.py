"""Cells, one controller built on one scenario and simulated over noise seeds, run in this
process or as Ray tasks (the cluster itself: :mod:`trajtrack.cluster`).

On Ray every build is a task that holds ``BUILD_CPUS`` CPUs (the most a build keeps busy,
so that no run is timed beside one) and every simulation a task of one CPU that takes the
build's result: on a cluster the builds of several cells run side by side on its nodes,
and beside the runs of the cells built before them. At most ``window`` cells are in flight
(their controllers held in the object store). Warnings a build raises come back with it
and are raised again here; a :class:`~trajtrack.errors.ConfigError` it raises ends
:func:`run_cells` as it would in this process.
"""

from __future__ import annotations

import sys
import warnings
from typing import Any, Callable, NamedTuple, Sequence

from . import interrupts
from .cluster import TASK_RETRIES, connect, import_ray
from .controllers.registry import FILE_MODULES
from .errors import ConfigError
from .progress import bar as progress_bar
from .scenario import Scenario
from .simulate import SimResult, simulate

__all__ = ["TASK_RETRIES", "Cell", "connect", "import_ray", "run_cells"]

BUILD_CPUS = 2   # CPUs a build holds on Ray: CEC compiles its two solvers at once, GPI's sweeps use every thread


class Cell(NamedTuple):
    """One ``controller`` (a class) built on ``scenario`` with keyword ``options`` and
    simulated once per noise seed in ``seeds`` (with ``noise``); ``name`` labels it in the
    progress bar."""

    name: str
    scenario: Scenario
    controller: type
    options: dict[str, Any]
    seeds: list[int]
    noise: bool = True

    def build(self) -> Any:
        """The controller (its solver set-up or GPI solve happen here)."""
        return self.controller(self.scenario, **self.options)


OnRun = Callable[[int, SimResult], None]
OnCell = Callable[[int, list[SimResult]], None]


def run_cells(cells: Sequence[Cell], use_ray: bool = False, progress: bool = True,
              on_cell: OnCell | None = None, window: int | None = None) -> list[list[SimResult]]:
    """Each cell's runs, one SimResult per seed in seed order; ``on_cell(index, runs)`` is
    called as each cell finishes. ``use_ray``: as Ray tasks, at most ``window`` cells in
    flight (default: twice the cluster's CPUs)."""
    with progress_bar(sum(len(c.seeds) for c in cells), "runs", "run", progress) as bar:
        def on_run(i: int, result: SimResult) -> None:
            where = f"{cells[i].name} seed {result.seed}"
            bar.set_postfix_str(where)
            bar.update(1)
            interrupts.phase(where)       # a marker for tests, where no bar is drawn

        if use_ray and cells:
            return _run_on_ray(cells, on_run, on_cell or (lambda i, runs: None), window)
        out = []
        for i, c in enumerate(cells):
            bar.set_postfix_str(f"{c.name}: building")
            ctrl = c.build()
            out.append([])
            for seed in c.seeds:
                out[-1].append(simulate(c.scenario, ctrl, seed=seed, noise=c.noise))
                on_run(i, out[-1][-1])
            if on_cell is not None:
                on_cell(i, out[-1])
        return out


def _build_task(cell: Cell) -> tuple[Any, tuple[ConfigError | None, list[tuple[type, str]]]]:
    """(the controller or None, (the ConfigError that stopped it or None, its warnings))."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            ctrl, error = cell.build(), None
        except ConfigError as exc:
            ctrl, error = None, exc
    return ctrl, (error, [(w.category, str(w.message)) for w in caught])


def _simulate_task(scenario: Scenario, controller: Any, seed: int, noise: bool) -> SimResult | None:
    return None if controller is None else simulate(scenario, controller, seed=seed, noise=noise)


def _run_on_ray(cells: Sequence[Cell], on_run: OnRun, on_cell: OnCell, window: int | None) -> list[list[SimResult]]:
    ray = connect()
    from ray import cloudpickle

    for name in FILE_MODULES:     # a controller from a file is sent by value: no worker can import it
        cloudpickle.register_pickle_by_value(sys.modules[name])
    window = window or max(2, 2 * int(ray.cluster_resources().get("CPU", 1)))
    node_cpus = max(int(n["Resources"].get("CPU", 1)) for n in ray.nodes() if n["Alive"])
    build = ray.remote(max_retries=TASK_RETRIES, retry_exceptions=False, num_returns=2,
                       num_cpus=min(BUILD_CPUS, node_cpus))(_build_task)
    task = ray.remote(max_retries=TASK_RETRIES, retry_exceptions=False)(_simulate_task)
    results: list[list[Any]] = [[None] * len(c.seeds) for c in cells]
    pending: dict[Any, tuple[int, int]] = {}       # ref -> (cell, seed index; −1: the build's report)
    left: dict[int, int] = {}                      # cell -> its refs still pending
    submitted = 0
    try:
        while submitted < len(cells) or pending:
            while submitted < len(cells) and len(left) < window:
                c = cells[submitted]
                ctrl, report = build.remote(c)
                pending[report] = (submitted, -1)
                for k, seed in enumerate(c.seeds):
                    pending[task.remote(c.scenario, ctrl, seed, c.noise)] = (submitted, k)
                left[submitted] = len(c.seeds) + 1
                submitted += 1
            done, _ = ray.wait(list(pending), num_returns=1)
            i, k = pending.pop(done[0])
            value = ray.get(done[0])
            if k < 0:
                error, caught = value
                for category, message in caught:
                    warnings.warn(message, category, stacklevel=2)
                if error is not None:
                    raise error
            elif value is not None:               # None: its build failed, and its report says why
                results[i][k] = value
                on_run(i, value)
            left[i] -= 1
            if not left[i]:
                del left[i]
                on_cell(i, results[i])
    finally:
        for ref in pending:
            ray.cancel(ref)
    return results
