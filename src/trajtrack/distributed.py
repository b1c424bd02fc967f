"""Independent simulations as Ray tasks (the cluster itself: :mod:`trajtrack.cluster`)."""

from __future__ import annotations

import sys
from typing import Any, Callable, Sequence

from .cluster import TASK_RETRIES, connect, import_ray
from .controllers.registry import FILE_MODULES
from .scenario import Scenario
from .simulate import SimResult, simulate

__all__ = ["TASK_RETRIES", "connect", "import_ray", "simulate_many"]


def _simulate_task(scenario: Scenario, controller: Any, seed: int, noise: bool) -> SimResult:
    return simulate(scenario, controller, seed=seed, noise=noise)


def simulate_many(jobs: Sequence[tuple[Scenario, Any, int, bool]],
                  on_done: Callable[[int, SimResult], None] | None = None) -> list[SimResult]:
    """Run ``simulate(scenario, controller, seed, noise)`` for each job as a Ray task.

    Controllers are put in the object store once each (identical objects are shared; the
    class of one loaded from a file, see :mod:`~trajtrack.controllers.registry`, by value),
    results are gathered as they finish (``on_done(index, result)`` is called then) and
    returned in job order. Tasks whose worker dies are retried.
    """
    ray = connect()
    from ray import cloudpickle

    for name in FILE_MODULES:     # a controller from a file is sent by value: no worker can import it
        cloudpickle.register_pickle_by_value(sys.modules[name])
    task = ray.remote(max_retries=TASK_RETRIES, retry_exceptions=False)(_simulate_task)
    refs_by_id: dict[int, Any] = {}
    pending = {}
    for i, (scenario, ctrl, seed, noise) in enumerate(jobs):
        ref = refs_by_id.setdefault(id(ctrl), ray.put(ctrl))
        pending[task.remote(scenario, ref, seed, noise)] = i
    results: list[SimResult | None] = [None] * len(jobs)
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            i = pending.pop(ref)
            results[i] = ray.get(ref)
            if on_done is not None:
                on_done(i, results[i])
    return list(results)  # type: ignore[arg-type]
